# Set-up and entry points. `make demo` and `make test` work on a fresh Debian machine:
# they install system packages, create .venv with Python 3.12 and install the project.
SHELL := /bin/bash
PYTHON312 ?= $(shell (pyenv prefix 3.12.1 2>/dev/null || pyenv prefix 3.12 2>/dev/null) | head -n1)/bin/python3.12
ifeq ($(wildcard $(PYTHON312)),)
PYTHON312 := $(firstword $(wildcard $(HOME)/.pyenv/versions/3.12*/bin/python3.12) $(shell command -v python3.12))
endif
VENV := .venv
PY := $(VENV)/bin/python
SYSTEM_PACKAGES := ffmpeg libegl1 libosmesa6 libgl1-mesa-dri
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
# pytest-xdist workers: one per core, at most 4 (TEST_WORKERS=0: the suite in one process).
TEST_WORKERS ?= $(shell n=$$(nproc); echo $$(( n < 4 ? n : 4 )))
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test lint install system-packages clean

demo: $(VENV)/.installed
	$(VENV)/bin/de-distill demo

test: $(VENV)/.installed
	@echo "cpu: $$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs);" \
	  "flags: $$(grep -owE 'avx2|avx512f|amx_bf16' /proc/cpuinfo | sort -u | xargs)"
	$(PY) -m pytest -q --durations=15 -n $(TEST_WORKERS) --dist worksteal tests
	$(VENV)/bin/ruff check de_distill tests bench docs plugins

lint: $(VENV)/.installed
	$(VENV)/bin/ruff check de_distill tests bench docs plugins

install: $(VENV)/.installed

system-packages:
	@if ! dpkg -s $(SYSTEM_PACKAGES) >/dev/null 2>&1; then \
	  $(SUDO) apt-get update -qq && $(SUDO) apt-get install -y -qq $(SYSTEM_PACKAGES); fi

PLUGINS := plugins/lerobot_env_rgb_stacking plugins/lerobot_policy_de_distill

$(VENV)/.installed: pyproject.toml $(PLUGINS:%=%/pyproject.toml) | system-packages
	@test -n "$(PYTHON312)" || { echo "error: Python 3.12 not found; install it (pyenv install 3.12.1) or pass PYTHON312=/path/to/python3.12"; exit 2; }
	test -x $(PY) || $(PYTHON312) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[dev]"
	# LeRobot imports plug-ins by distribution name (lerobot_env_*, lerobot_policy_*):
	# --env.type=rgb_stacking, --policy.type=de_executor / de_monolithic.
	$(PY) -m pip install -q --no-deps $(PLUGINS:%=-e %)
	# Official RGB-object meshes only: --no-deps keeps its mujoco/dm_control pins out of the resolve.
	$(PY) -m pip install -q --no-deps dm-robotics-manipulation==0.10.0
	touch $@

clean:
	rm -rf $(VENV) outputs
