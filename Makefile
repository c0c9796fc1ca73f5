# Two-command bootstrap:  make setup  /  make test
#
# Each setup step writes a stamp under $(VENV)/ whose prerequisites are that
# step's inputs, so a second `make setup` does nothing (and calls no pip).

VENV   ?= .venv
PY     := $(VENV)/bin/python
JOBS   ?= 2
# pytest-xdist workers of `make test`, each taking a whole group at a time (a file, or the
# wall-clock-bound files together: see test/conftest.py): two for the CPU-bound files on two cores,
# one for the real-time graphs that mostly wait.
TEST_WORKERS ?= 3

# DDS stays on this machine unless the caller sets the range explicitly.
ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_AUTOMATIC_DISCOVERY_RANGE
export VENV JOBS
# The caches and settings that tools keep in the home directory (pip's downloads, matplotlib's
# font list, Chromium's profile of the browser tests) go to .cache/ in the checkout instead:
# nothing a make target runs writes outside the repository.
CACHE_HOME := $(CURDIR)/.cache
export XDG_CACHE_HOME := $(CACHE_HOME)
export XDG_CONFIG_HOME := $(CACHE_HOME)/config
export MPLCONFIGDIR := $(CACHE_HOME)/matplotlib
export PIP_CACHE_DIR := $(CACHE_HOME)/pip
# Every node process imports numpy, rclpy and the project: without its bytecode cache (a
# container's PYTHONDONTWRITEBYTECODE=1) each one compiles the project's modules again, about a
# tenth of a short run's CPU. The caches go to __pycache__/ beside the sources, inside the checkout.
unexport PYTHONDONTWRITEBYTECODE

BOOTSTRAP := tools/bootstrap.sh

REQS          := pyproject.toml requirements/bootstrap.txt
IFACE_SOURCES := dp_interfaces/package.xml dp_interfaces/CMakeLists.txt \
                 $(wildcard dp_interfaces/msg/*.msg) $(wildcard dp_interfaces/srv/*.srv) \
                 $(wildcard dp_interfaces/action/*.action)

STAMP_PIP        := $(VENV)/.stamp-pip
STAMP_MEND       := $(VENV)/.stamp-mend
STAMP_INTERFACES := $(VENV)/.stamp-interfaces

.PHONY: all venv setup lint test test-netns browser run bench docs docs-figures clean
.DELETE_ON_ERROR:

all: setup

venv setup: $(STAMP_PIP) $(STAMP_MEND) $(STAMP_INTERFACES)

$(STAMP_PIP): $(REQS) $(BOOTSTRAP)
	bash $(BOOTSTRAP) pip
	@touch $@

$(STAMP_MEND): $(STAMP_PIP) tools/mend_cmake_exports.py
	bash $(BOOTSTRAP) mend
	@touch $@

$(STAMP_INTERFACES): $(STAMP_MEND) $(IFACE_SOURCES)
	bash $(BOOTSTRAP) interfaces
	@touch $@

# Format, lint, layering and types: ruff, import-linter (the contracts in
# pyproject.toml) and mypy on the core. lint-imports runs from tools/ so that
# the package folders of the checkout are not taken for namespace packages.
lint: setup
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/ruff check .
	cd tools && $(abspath $(VENV))/bin/lint-imports ../pyproject.toml
	$(VENV)/bin/mypy

# Every test, the two-namespace ones (marker netns: root only, they skip elsewhere) among them;
# the 25 slowest are listed, so that the suite's time can be watched. The lint and the strict
# docs build go first.
test: lint docs browser
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup --durations=25 test

# The console's browser tests drive Debian's chromium. As root (CI) it is installed when missing;
# otherwise nothing is done, and those tests skip, naming why (README: "The operator console").
browser:
	@bash $(BOOTSTRAP) browser

# The two-namespace tests alone.
test-netns: setup
	$(PY) -m pytest -q -m netns test

# The paper's four experiments through the node graph: runs/paper/ (bags,
# summaries, figures, report.md). Re-running replaces the previous results.
run: setup
	$(PY) -m dp_analysis.paper --out runs/paper --force

bench: setup
	$(PY) bench/run_bench.py

# The documentation, strict: every page generated from its source (the performance page from
# bench/results.json, the paper results from runs/paper/report.md when it exists), every relative
# link of README.md and docs/ checked, then MkDocs in strict mode (any warning fails) into build/docs.
DOCS_SITE ?= build/docs
docs: setup
	$(PY) tools/gen_docs.py
	$(PY) tools/check_links.py README.md docs
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict --clean --site-dir $(DOCS_SITE)

# The committed figures of README.md and docs/ (docs/img/), from the in-process reference simulation.
docs-figures: setup
	$(PY) tools/doc_figures.py

clean:
	rm -rf $(VENV) .cache build docs/generated *.egg-info src/*.egg-info .pytest_cache .hypothesis .mypy_cache .ruff_cache tools/.import_linter_cache
	find . -path ./.git -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +
