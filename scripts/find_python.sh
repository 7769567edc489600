#!/usr/bin/env bash
# Print the path of a Python >= 3.12 interpreter, or explain how to get one and exit 1.
# Order: $PYTHON; then for 3.12, 3.13, 3.14: pythonX.Y on PATH and pyenv's installed X.Y
# (3.12 first: it is the version the dependency pins are tested with); then python3.
# pyenv shims refuse versions that are not selected, so every candidate is probed.
set -u
ok() { "$1" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' >/dev/null 2>&1; }
root=$(pyenv root 2>/dev/null || echo "${PYENV_ROOT:-$HOME/.pyenv}")
candidates=()
[ -n "${PYTHON:-}" ] && candidates+=("$PYTHON")
for minor in 12 13 14; do
  p=$(command -v "python3.$minor" 2>/dev/null) && candidates+=("$p")
  for q in $(ls -d "$root"/versions/3."$minor".*/bin/python3 2>/dev/null | sort -rV); do candidates+=("$q"); done
done
p=$(command -v python3 2>/dev/null) && candidates+=("$p")
for p in "${candidates[@]}"; do
  if ok "$p"; then
    "$p" -c 'import sys; print(sys.executable)'
    exit 0
  fi
done
cat >&2 <<'MSG'
error: no Python >= 3.12 found (lerobot 0.6 needs it).
Install one, then run make again, e.g.:
  pyenv install 3.12                                   # with pyenv
  sudo apt-get install python3.12 python3.12-venv      # Debian/Ubuntu releases that ship 3.12
  brew install python@3.12                             # macOS
or name an interpreter:  make test PYTHON=/path/to/python3.12
MSG
exit 1
