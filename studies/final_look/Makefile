# The sealed final look (issue 34); run from this folder: `make look`, once, after plan.json is committed.
include ../common.mk

.PHONY: look

# Every policy and planner of plan.json on the episodes of the root derived from the plan's commit, logged to the
# test log first; its record is studies/final_look/look/ (results.json, results.md). A second run is refused; a
# look cut short continues where it stopped.
look:
	cd $(ROOT) && $(PY) -m studies.final_look.look --plan studies/final_look/plan.json --out studies/final_look/look \
		--test-log $(TEST_LOG)
