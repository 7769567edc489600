#!/usr/bin/env bash
# Print the path of a Python >= 3.12 interpreter, or explain how to get one and exit 1.
# Order: $PYTHON, python3.13/python3.12/python3 on PATH, then pyenv's installed versions
# (pyenv shims refuse versions that are not selected, so they are probed, not trusted).
set -u
ok() { "$1" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' >/dev/null 2>&1; }
candidates=()
[ -n "${PYTHON:-}" ] && candidates+=("$PYTHON")
for name in python3.13 python3.12 python3; do
  p=$(command -v "$name" 2>/dev/null) && candidates+=("$p")
done
root=$(pyenv root 2>/dev/null || echo "${PYENV_ROOT:-$HOME/.pyenv}")
for p in $(ls -d "$root"/versions/3.1[2-9]*/bin/python3 2>/dev/null | sort -rV); do candidates+=("$p"); done
for p in /usr/local/bin/python3.1[2-9] /usr/bin/python3.1[2-9]; do [ -x "$p" ] && candidates+=("$p"); done
for p in "${candidates[@]}"; do
  if ok "$p"; then
    "$p" -c 'import sys; print(sys.executable)'
    exit 0
  fi
done
cat >&2 <<'MSG'
error: no Python >= 3.12 found (lerobot 0.6 needs it).
Install one, then run make again, e.g.:
  pyenv install 3.12            # with pyenv
  sudo apt-get install python3.12 python3.12-venv   # Debian/Ubuntu with 3.12 packages
  brew install python@3.12      # macOS
or point to an interpreter:  make PYTHON=/path/to/python3.12 ...
MSG
exit 1
