# Two commands for a newcomer: `make demo` and `make test`.
# Both create .venv with a Python >= 3.12 found by scripts/find_python.sh and install the
# project into it (about 2-3 minutes and 6 GB the first time; later runs reuse it).

VENV  := .venv
PY    := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install demo test lint clean

install: $(STAMP)

$(STAMP): pyproject.toml plugins/lerobot_policy_handroid/pyproject.toml plugins/lerobot_robot_handroid/pyproject.toml
	@python="$$(scripts/find_python.sh)" || exit 1; \
	echo "==> creating $(VENV) with $$python"; \
	"$$python" -m venv $(VENV)
	@echo "==> installing the toolkit and its dependencies (lerobot, torch, mujoco, ...)"
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet --progress-bar off -e ".[test]" -e plugins/lerobot_policy_handroid \
		-e plugins/lerobot_robot_handroid
	@touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/handroid demo

test: $(STAMP)
	$(VENV)/bin/python -m pytest

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

clean:
	rm -rf $(VENV) .pytest_cache
