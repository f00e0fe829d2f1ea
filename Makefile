# The two commands a fresh machine needs: `make report` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: test test-fast report benchmark paper bench install clean chromium

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# torch is pinned here (a CPU build lies on these machines); pyproject keeps a range.
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

# Headless Chromium for the report's browser test (Debian's package; idempotent).
chromium:
	command -v chromium >/dev/null || (apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium)

# One pytest worker per core (pytest-xdist): the whole suite; test-fast leaves out the slow tests
# (the inner loop).
test: $(STAMP) chromium
	$(PY) -m pytest -q -n auto

test-fast: $(STAMP)
	$(PY) -m pytest -q -n auto -m "not slow"

# The main job: the headline comparison (zero, the classical laws, the shipped agents: the
# catalogue's "headline" policies) on the first 300 episodes of the flight setting v2's and the ideal
# env's held-out suites, with the oracle row where it was solved.  Every episode and every seed:
# make benchmark.
report: $(STAMP)
	@echo "make report: the headline comparison on the first 300 episodes of flight-heldout-v2 and train-heldout, the two flown side by side (every episode, every seed: make benchmark)"
	$(PY) -m eval --policies headline --suite flight-heldout-v2 --episodes 300 --trajectories 1 --workers 1 --no-progress --out reports/flight & flight=$$!; \
	$(PY) -m eval --policies headline --suite train-heldout --episodes 300 --trajectories 1 --workers 1 --no-progress --out reports/eval & ideal=$$!; \
	wait $$flight; flight_rc=$$?; wait $$ideal; ideal_rc=$$?; [ $$flight_rc -eq 0 ] && [ $$ideal_rc -eq 0 ]

# Every seed of every configuration on every frozen suite (reports/BENCHMARK.md; what the shipped
# cache holds is read, not flown), then the crossover of guided descent against the lander's
# divert authority.
benchmark: $(STAMP)
	$(PY) -m eval.benchmark --workers 2
	$(PY) -m eval.crossover --policies pd,pid,flight_law,flight_law_mission,flight_agent --suite flight-heldout-v2 --episodes 300 --workers 2 --out reports/crossover

paper: $(STAMP)
	$(PY) -m eval.paper --out reports/paper

# LunarLander (the speed bar) needs Box2D and pygame: the bench extra
bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[bench]'
	$(PY) -m chute_env.bench

clean:
	rm -rf $(VENV) reports runs
