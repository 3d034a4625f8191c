# Sourced by the bench scripts: sets `venv` to the peers' Python environment bench/.venv and
# creates it (numpy, scipy, opencv-python-headless from PyPI) on first use. Expects `repo`.
venv="$repo/bench/.venv"
if [[ ! -x "$venv/bin/python" ]]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet numpy scipy opencv-python-headless
fi
