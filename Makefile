# The README's commands. `make demo` and `make test` set up the virtual environment themselves.
VENV ?= .venv
PYTHON ?= python3
PY := $(VENV)/bin/python
STAMP := $(VENV)/.sb3_robust-installed
# How torch is installed, before the package (whose range torch>=2.8 this satisfies, so pip adds no other build).
# On the project's CI machines a CPU wheel of torch 2.13.0 is available locally and this pin picks it. Elsewhere
# pip takes PyPI's default wheel for your platform: on Linux that is the CUDA build (several GB). For the CPU
# build, use PyTorch's CPU wheel index, e.g.
#   make install TORCH_SPEC="torch --index-url https://download.pytorch.org/whl/cpu"
TORCH_SPEC ?= torch==2.13.0

.PHONY: install demo test test-crash test-all lint format docs benchmarks clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install $(TORCH_SPEC)
	$(PY) -m pip install -e ".[all]"
	touch $(STAMP)

install: $(STAMP)

# The demo needs the package alone (no MuJoCo, no zoo): a lighter install, unless `make install` has run
DEMO_STAMP := $(VENV)/.sb3_robust-demo-installed
$(DEMO_STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	test -f $(STAMP) || $(PY) -m pip install --upgrade pip
	test -f $(STAMP) || $(PY) -m pip install $(TORCH_SPEC)
	test -f $(STAMP) || $(PY) -m pip install -e .
	touch $(DEMO_STAMP)

# CVaRReinforce with and without its VaR constraint on the Random Barrier's route decision, 30 000 steps each,
# both evaluated as the wall turns up more often: table, CSV and PNG in demo_output/ (about two minutes)
demo: $(DEMO_STAMP)
	$(PY) -m sb3_robust.demo --out demo_output

# The test suite. `make test-crash` runs the tests that kill processes mid-save or mid-trial and the PostgreSQL
# tuning tests (CI runs both targets); `make test-all` runs everything, the slow learning tests included.
# --dist loadgroup: the tests marked xdist_group that share an expensive module fixture (a CLI run, a study) run in
# one worker, which builds the fixture once.
PYTEST := $(PY) -m pytest -n 2 --dist loadgroup --durations=15
test: install
	$(PYTEST) -m "not slow and not crash" tests

test-crash: install
	$(PYTEST) -m crash tests

test-all: install
	$(PYTEST) tests

lint: install
	$(VENV)/bin/ruff check sb3_robust tests benchmarks
	$(VENV)/bin/ruff format --check sb3_robust tests benchmarks
	$(VENV)/bin/mypy sb3_robust

format: install
	$(VENV)/bin/ruff check --fix sb3_robust tests benchmarks
	$(VENV)/bin/ruff format sb3_robust tests benchmarks

docs: install
	$(VENV)/bin/sphinx-build -W --keep-going -b html docs docs/_build/html

# The throughput ratios of every algorithm against its SB3 base (a few minutes each; the learning benchmarks are
# longer: see benchmarks/*.py and the docs' "Results" sections)
benchmarks: install
	$(PY) benchmarks/throughput.py --algo ar_ddpg
	$(PY) benchmarks/throughput.py --algo aeap --rounds 3 --steps 1000 --acting
	$(PY) benchmarks/throughput.py --algo gamid_td3 --rounds 3 --steps 500 --acting
	$(PY) benchmarks/throughput.py --algo cvar_reinforce --rounds 5 --steps 5000
	$(PY) benchmarks/evaluation.py throughput --rounds 3

clean:
	rm -rf docs/_build demo_output .pytest_cache .ruff_cache
