# Two entry points for a fresh machine with Python >= 3.11 and make:
#   make reproduce   install into .venv, reproduce Table 1 at the quick scale (minutes)
#   make test        install into .venv, run the test suite
#   make docs        install the docs extra, build the site into docs/_build/html (warnings fail)
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.installed-docs

.PHONY: install reproduce test lint bench docs check-site clean

$(STAMP): pyproject.toml
	$(PYTHON) -c 'import sys; assert sys.version_info >= (3, 11), "Python >= 3.11 is required"'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,distributed]'
	touch $(STAMP)

install: $(STAMP)

reproduce: $(STAMP)
	$(BIN)/python examples/reproduce_table1.py --scale quick --out results/quick

# The docs extra too: tests/test_docs_site.py drives chromium through Playwright.
test: $(STAMP) $(DOCS_STAMP)
	$(BIN)/python -m pytest -q

$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[docs]'
	touch $(DOCS_STAMP)

# Offline, nitpicky, every warning an error (-E: every page read again, so no warning hides in a
# cached page); the gallery's examples run during the build.
docs: $(DOCS_STAMP)
	@start=$$(date +%s); \
	$(BIN)/python -m sphinx -b html -E -n -W --keep-going docs docs/_build/html || exit 1; \
	echo "docs built in $$(( $$(date +%s) - start )) s: docs/_build/html/index.html"

# The built site in headless Chromium (Debian's package): console errors, missing images.
check-site: $(DOCS_STAMP)
	$(BIN)/python docs/check_site.py

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	for f in benchmarks/bench_*.py; do $(BIN)/python $$f || exit 1; done

clean:
	rm -rf $(VENV) build *.egg-info docs/_build docs/api docs/generated_gallery
