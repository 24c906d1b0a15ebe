# The two commands of the README: `make run` (the paper's scenario through the real nodes) and
# `make test` (the whole suite: `make check`, then `make test-container`). `make check` is
# ruff, mypy and pytest without the containers; `make check-fast` the numerics only (no ROS
# process, nothing slow: the developers' quick loop, docs/development.md); `make test-container`
# builds the image and runs its containers (docker/provision.sh makes the engine, Compose v2,
# the base image and the image, then pytest runs the compose scenarios). All create the venv
# when it is missing.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
PACKAGES := hsv_bag hsv_sim hsv_controller gm_tuner ros2_ws/src/hsv_bringup
OUT ?= results
# setuptools reports every editable install of a package in this flat layout (hsv_bag/hsv_bag)
# with a 12-line "Editable installation" block, an InformationOnly warning: a folder named as the
# package in the working directory may take precedence over it in imports. Here such a folder
# is the package itself, so the block says nothing to act on; this filter hides that one
# message and no other warning of the build.
QUIET_EDITABLE := PYTHONWARNINGS='ignore:Editable installation:UserWarning'

.PHONY: venv run test check check-fast test-container lint format bench mutants clean

$(STAMP): requirements.txt $(foreach p,$(PACKAGES),$(p)/setup.py)
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check --upgrade pip
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(QUIET_EDITABLE) $(PY) -m pip install --quiet --disable-pip-version-check --no-deps $(foreach p,$(PACKAGES),-e $(p))
	touch $(STAMP)

venv: $(STAMP)

run: $(STAMP)
	$(VENV)/bin/hsv demo --out $(OUT)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

test: check test-container

# pytest-xdist workers of `make check` (docs/development.md): more than the two cores, because a
# ROS test spends much of its time waiting (DDS discovery, runs at real time) while the numerics
# of another keep the cores busy. TEST_WORKERS=0 runs the suite in one process.
TEST_WORKERS ?= 4
check: lint
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadgroup tests

check-fast: $(STAMP)
	$(PY) -m pytest -m "not ros and not slow and not container" tests

test-container: $(STAMP)
	docker/provision.sh
	$(PY) -m pytest -m container tests

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done

# Mutation check of the numerical packages, the bag library and the newer code (tests/mutants.py;
# --group new for the newer code alone; about an hour on two loaded cores).
mutants: $(STAMP)
	$(PY) tests/mutants.py

clean:
	rm -rf $(VENV) build install log ros2_ws/build ros2_ws/install ros2_ws/log
