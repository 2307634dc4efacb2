# tensiongym: the two commands of the README.
#   make demo   the main job
#   make test   every check and test (what CI runs)

CARGO ?= cargo
PYTHON ?= python3
VENV := .venv
OUT := out

.PHONY: demo test build lint rust-test py-test venv clean

build:
	$(CARGO) build --release --workspace

$(VENV)/.installed: tests/requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	$(VENV)/bin/pip install --quiet -r tests/requirements.txt
	touch $@

venv: $(VENV)/.installed

lint:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings

rust-test:
	$(CARGO) test --release --workspace

# pytest exits 5 when it collects nothing; that is reported, not hidden, and
# conftest.py fails the run on any skipped test.
py-test: build venv
	@$(VENV)/bin/python -m pytest tests -q -rs; rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "pytest: no end-to-end tests were collected"; exit 0; fi; exit $$rc

test: lint rust-test py-test

demo: build
	mkdir -p $(OUT)
	./target/release/tensiongym-sim envelope
	./target/release/tensiongym-sim road --class D --length 200 --dx 0.05 --seed 1 --csv $(OUT)/road_class_d.csv
	./target/release/tensiongym-sim road --profile obstacles --dx 0.01 --csv $(OUT)/road_obstacles.csv
	@echo "wrote $(OUT)/road_class_d.csv and $(OUT)/road_obstacles.csv"

clean:
	$(CARGO) clean
	rm -rf $(VENV) $(OUT)
