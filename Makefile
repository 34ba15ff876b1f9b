# The README's two commands: `make test` and `make demo`. Both install what they need.
SHELL := /bin/bash
# mypy checks every layer but the rclpy nodes (rclpy ships no type stubs).
TYPED_MODULES := $(shell find sdp_ros -name '*.py' -not -path 'sdp_ros/nodes/*' | sort)
PYTEST_ARGS ?=
# pytest-xdist workers for `make test`: the node tests mostly wait on DDS and replays (the
# serial suite used 43 % of one core), so two workers on the 2-core CI machine roughly halve the
# wall time; each worker has its own ROS domain ids (sdp_ros.tools.ros_env.worker_domain_ids).
# TEST_WORKERS=0 runs in one process.
TEST_WORKERS ?= 2
# `make mutation MODULES=sync`: mutation check of pure modules (tools/mutation.py --list);
# FUNCTIONS='fuse_ranking box_iou' restricts one module to those functions.
MODULES ?= sync image_io det_metrics saliency_metrics bd_regions bd_color bd_equations \
  discovery_overlap discovery_fusion discovery_rules discovery_offsets focus_tracking \
  detections sdp_regions discovery_metrics
FUNCTIONS ?=

.PHONY: setup test lint demo bags benchmark mutation clean

setup:
	bash tools/setup.sh

lint: setup
	source tools/env.sh && ruff check sdp_ros test tools && \
	  mypy --ignore-missing-imports --follow-imports=silent $(TYPED_MODULES)
	source tools/env.sh && python tools/check_layers.py

test: lint
	source tools/env.sh && python -m pytest test -p no:cacheprovider -n $(TEST_WORKERS) $(PYTEST_ARGS)

demo: setup
	source tools/env.sh && python -m sdp_ros.tools.demo --out out/demo

bags: setup
	source tools/env.sh && sdp-make-bags --out bags

benchmark: setup
	source tools/env.sh && sdp-benchmark --out out/benchmark

# Not in CI (minutes per module); results and accepted mutants: docs/results/mutation.md.
mutation: setup
	source tools/env.sh && python tools/mutation.py $(MODULES) $(if $(FUNCTIONS),--functions $(FUNCTIONS))

clean:
	rm -rf build install log out
