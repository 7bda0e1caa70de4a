# MIND framework: set-up, tests, demo.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
# CPU wheel by default; GPU users: make setup TORCH_SPEC="torch==2.13.0" TORCH_INDEX=<their CUDA index>
TORCH_SPEC ?= torch==2.13.0
TORCH_INDEX ?=

.PHONY: setup test demo lint bench reproduce reproduce-quick clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX),) "$(TORCH_SPEC)"
	$(PIP) install -q -e ".[dev]"
	touch $@

setup: $(VENV)/.installed

test: setup
	$(PY) -m pytest -q -m "not slow" tests

demo: setup
	$(PY) -m mind.demo

lint: setup
	$(VENV)/bin/ruff check mind tests benchmarks train.py evaluate.py

bench: setup
	$(PY) -m benchmarks.run_all

# Regenerate every committed table, figure and benchmark report from the shipped checkpoint.
# The committed tables use 10 Table II sequences per kind and 10 Table III suite episodes (CPU
# budget); the paper's sizes: make reproduce TABLE2_ARGS=task.num_sequences=50 TABLE3_ARGS=task.num_episodes=100
TABLE2_ARGS ?= task.num_sequences=10
TABLE3_ARGS ?= task.num_episodes=10
reproduce: setup
	$(PY) evaluate.py -m experiment=table1
	$(PY) -m mind.viz.conditioned ckpt_path=checkpoints/mind_cpu.ckpt out=results/figures/fig8_conditioned.png
	$(PY) evaluate.py -m experiment=table2 planner=ss,aime,bf_srch data.kind=highway,street,intersection $(TABLE2_ARGS)
	$(PY) evaluate.py -m experiment=table3 planner=mb_cp,nn_cp,aime $(TABLE3_ARGS)
	$(PY) -m benchmarks.run_all

# The same pipeline on a few sequences, in minutes, into $(QUICK_DIR) (committed results untouched).
QUICK_DIR ?= /tmp/mind-quick
reproduce-quick: setup
	$(PY) evaluate.py -m experiment=table1 hydra.sweeper.params.data=synthetic data.synthetic.num_test=16 \
	  hydra.sweep.dir=$(QUICK_DIR)/multirun/table1 hydra.callbacks.aggregate.results_dir=$(QUICK_DIR)
	$(PY) evaluate.py -m experiment=table1 hydra.sweeper.params.data=av2_samples \
	  hydra.sweep.dir=$(QUICK_DIR)/multirun/table1 hydra.callbacks.aggregate.results_dir=$(QUICK_DIR)
	$(PY) evaluate.py -m experiment=table2 planner=ss,aime,bf_srch data.kind=highway,street,intersection \
	  task.num_sequences=1 planner.tree.max_depth=2 task.reference.max_depth=2 task.render_figure=false \
	  task.reference_cache_dir=$(QUICK_DIR)/aime_reference \
	  hydra.sweep.dir=$(QUICK_DIR)/multirun/table2 hydra.callbacks.aggregate.results_dir=$(QUICK_DIR)
	$(PY) evaluate.py -m experiment=table3 planner=mb_cp,nn_cp,aime scenario=scen1,suite \
	  task.num_episodes=1 sim.av2.config.episode_length_s=4.6 sim.synthetic.config.episode_length_s=5.4 \
	  hydra.sweep.dir=$(QUICK_DIR)/multirun/table3 hydra.callbacks.aggregate.results_dir=$(QUICK_DIR)
	@ls -l $(QUICK_DIR)/table1.md $(QUICK_DIR)/table2.md $(QUICK_DIR)/table3.md

clean:
	rm -rf $(VENV) .pytest_cache outputs multirun
