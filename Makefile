# The README's two commands: `make test` and `make demo`. Both install what they need.
SHELL := /bin/bash
PURE_MODULES := $(shell ls sdp_ros/*.py)
PYTEST_ARGS ?=

.PHONY: setup test lint demo bags benchmark clean

setup:
	bash tools/setup.sh

lint: setup
	source tools/env.sh && ruff check sdp_ros test && \
	  mypy --ignore-missing-imports --follow-imports=silent $(PURE_MODULES)
	source tools/env.sh && python tools/check_pure.py

test: lint
	source tools/env.sh && python -m pytest test -p no:cacheprovider $(PYTEST_ARGS)

demo: setup
	source tools/env.sh && python -m sdp_ros.demo --out out/demo

bags: setup
	source tools/env.sh && sdp-make-bags --out bags

benchmark: setup
	source tools/env.sh && sdp-benchmark --out out/benchmark

clean:
	rm -rf build install log out
