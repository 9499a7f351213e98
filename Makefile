# Two commands on a fresh machine: `make run` and `make test`.
# Each installs only what is missing: SWI-Prolog from the distribution, then
# the virtual environment with the project installed editable (which compiles
# kb/engine/_swipl.c, the C side of the Prolog bridge, with the machine's gcc).

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
HOST   ?= 127.0.0.1
PORT   ?= 8000
DATA   ?= data

ROS_STAMP := $(VENV)/.ros-installed

.PHONY: run test bench install swipl cc ros-debs wrk chromium poppler postgresql clean

# $(call apt-unless,TEST,PACKAGES): installs PACKAGES with apt, without questions, as root
# or through sudo, unless the shell command TEST succeeds.
apt-unless = $(1) >/dev/null 2>&1 || { \
  echo "installing $(2) (apt)"; \
  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
  $$SUDO apt-get update -qq && \
  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $(2); }

# $(call apt-install,COMMAND,PACKAGES): installs PACKAGES when COMMAND is not on the PATH.
apt-install = $(call apt-unless,command -v $(1),$(2))

# Whether $(PYTHON) has its C headers, which compiling kb/engine/_swipl.c needs.
HAS_PYTHON_H = $(PYTHON) -c "import os, sys, sysconfig; \
  sys.exit(not os.path.isfile(os.path.join(sysconfig.get_paths()['include'], 'Python.h')))"

install: $(STAMP) $(ROS_STAMP)

swipl:
	@$(call apt-install,swipl,swi-prolog-nox)

cc:
	@$(call apt-install,gcc,gcc libc6-dev)
	@$(call apt-unless,$(HAS_PYTHON_H),python3-dev)

$(STAMP): pyproject.toml client/pyproject.toml setup.py kb/engine/_swipl.c | swipl cc
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ./client -e '.[test,bench,train]'
	@touch $(STAMP)

# Debian's ROS 1 for `tracekb ros`: rospy, actionlib, genpy, the rosmaster (std_msgs and
# actionlib_msgs come with them).  Built for the system Python; service/ros/install.py links
# just these modules into the venv and generates our message classes with genpy.
HAS_ROS = { command -v rosmaster && /usr/bin/python3 -c "import rospy, actionlib, genpy, std_msgs.msg, actionlib_msgs.msg"; }

ros-debs:
	@$(call apt-unless,$(HAS_ROS),python3-rospy python3-actionlib python3-rosmaster python3-genpy python3-std-msgs python3-actionlib-msgs)

$(ROS_STAMP): $(STAMP) service/ros/install.py $(wildcard service/ros/interfaces/*/*/*) | ros-debs
	$(PY) -m tracekb.service.ros.install
	@touch $(ROS_STAMP)

run: install
	$(VENV)/bin/tracekb serve --data $(DATA) --host $(HOST) --port $(PORT)

# The suite in parallel (pytest-xdist), one worker per logical CPU (`auto` counts physical
# cores, which a 2-vCPU machine may have one of); a test file stays on one worker
# (--dist loadfile), so its module-scoped servers and knowledge bases are built once.
# TEST_WORKERS=0 runs it in one process.
TEST_WORKERS ?= logical

test: install chromium poppler postgresql
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

wrk:
	@$(call apt-install,wrk,wrk)

# The audit report's test renders the page in a real headless browser.
chromium:
	@$(call apt-install,chromium,chromium)

# ... and prints it to PDF, which the test rasterises and reads with poppler's tools.
poppler:
	@$(call apt-install,pdftoppm,poppler-utils)

# The PostgreSQL journal's tests (tests/postgres.py) start a real server: Debian's binaries.
postgresql:
	@$(call apt-unless,ls /usr/lib/postgresql/*/bin/initdb,postgresql)

bench: install wrk
	$(PY) -m bench.core
	$(PY) -m bench.rules
	$(PY) -m bench.world_state
	$(PY) -m bench.http
	$(PY) -m bench.audit
	$(PY) -m bench.export
	$(PY) -m bench.tactile
	$(PY) -m bench.vision

clean:
	rm -rf $(VENV) .pytest_cache
