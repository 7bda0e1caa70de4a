# MIND framework: set-up, tests, demo.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
# CPU wheel by default; GPU users: make setup TORCH_SPEC="torch==2.13.0" TORCH_INDEX=<their CUDA index>
TORCH_SPEC ?= torch==2.13.0
TORCH_INDEX ?=

.PHONY: setup test demo lint bench reproduce reproduce-quick episodes sweep-save sweep-restore clean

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

# Regenerate every committed table, figure, rendered episode and benchmark report from the shipped
# checkpoint (several hours on 2 cores). Each study is one experiment file, conf/experiment/<name>.yaml,
# that holds its sweep and writes its tables into results/:
# Table I, Table II on the paper's 50 synthetic sequences per kind, and Table III (the paper's planners
# and their ablation rows, one sweep). `make reproduce EXPERIMENTS="table2"` runs only those listed.
EXPERIMENTS ?= table1 table2 table3
reproduce: setup
	@set -e; for name in $(EXPERIMENTS); do echo "== experiment=$$name"; $(PY) evaluate.py -m experiment=$$name; done
	$(PY) -m mind.viz.conditioned ckpt_path=checkpoints/mind_cpu.ckpt out=results/figures/fig8_conditioned.png
	$(MAKE) episodes
	$(PY) -m benchmarks.run_all

# The rendered MIND episodes of results/episodes/: the four AV2 demos and one adversarial episode.
AV2_SAMPLES ?= ../shared/av2_samples
DEMO_IDS := 24520ce8-038f-4e5e-a455-8c06877504ab f4eaa49a-74a1-4829-81b2-052a650878c3 \
  08a8b0c9-f93f-4ade-bcaa-e5348aeca381 624a047f-598b-4d2f-ba4b-27e6699896dc
episodes: setup
	@set -e; for id in $(DEMO_IDS); do short=$${id%%-*}; \
	  $(PY) evaluate.py task=closed_loop planner=aime data=av2 data.root=$(AV2_SAMPLES) scenario=$$id render=true \
	    task.num_threads=1 hydra.run.dir=outputs/episodes/demo_$$short; \
	  cp outputs/episodes/demo_$$short/episode.gif results/episodes/demo_$$short.gif; \
	  cp outputs/episodes/demo_$$short/speed_accel.png results/episodes/demo_$$short\_speed_accel.png; \
	  cp outputs/episodes/demo_$$short/metrics.json results/episodes/demo_$$short\_metrics.json; done
	$(PY) evaluate.py task=closed_loop planner=aime data=av2 data.root=$(AV2_SAMPLES) \
	  scenario=24520ce8-038f-4e5e-a455-8c06877504ab sim@sim.av2=av2_adversarial render=true task.num_threads=1 \
	  hydra.run.dir=outputs/episodes/adversarial_24520ce8
	cp outputs/episodes/adversarial_24520ce8/episode.gif results/episodes/adversarial_24520ce8.gif
	cp outputs/episodes/adversarial_24520ce8/speed_accel.png results/episodes/adversarial_24520ce8_speed_accel.png
	cp outputs/episodes/adversarial_24520ce8/metrics.json results/episodes/adversarial_24520ce8_metrics.json

# The same pipeline on a few sequences, in minutes, into $(QUICK_DIR) (committed results untouched):
# the experiments of Tables I-III with smaller sweeps and fewer sequences / episodes.
QUICK_DIR ?= /tmp/mind-quick
reproduce-quick: setup
	$(PY) evaluate.py -m experiment=table1 hydra.sweeper.params.data=synthetic_av2_like data.synthetic.num_test=16 \
	  hydra.sweep.dir=$(QUICK_DIR)/multirun/table1 hydra.callbacks.aggregate.results_dir=$(QUICK_DIR)
	$(PY) evaluate.py -m experiment=table1 hydra.sweeper.params.data=av2_samples \
	  hydra.sweep.dir=$(QUICK_DIR)/multirun/table1 hydra.callbacks.aggregate.results_dir=$(QUICK_DIR)
	$(PY) evaluate.py -m experiment=table2 \
	  task.num_sequences=1 planner.tree.max_depth=2 task.reference.max_depth=2 task.render_figure=false \
	  task.reference_cache_dir=$(QUICK_DIR)/aime_reference \
	  hydra.sweep.dir=$(QUICK_DIR)/multirun/table2 hydra.callbacks.aggregate.results_dir=$(QUICK_DIR)
	$(PY) evaluate.py -m experiment=table3 scenario=scen1,suite planner=mb_cp,nn_cp,aime,aime_guard \
	  task.num_episodes=1 sim.av2.config.episode_length_s=4.6 sim.synthetic.config.episode_length_s=5.4 \
	  hydra.sweep.dir=$(QUICK_DIR)/multirun/table3 hydra.callbacks.aggregate.results_dir=$(QUICK_DIR)
	@ls -l $(QUICK_DIR)/table1.md $(QUICK_DIR)/table2.md $(QUICK_DIR)/table3.md $(QUICK_DIR)/table3_ablations.md

# A long sweep across sessions on machines that do not keep multirun/ (not committed): its records are
# mirrored in checkpoints/sweeps/<name>/ and committed as they grow; a fresh checkout restores them and
# runs the same command again, which skips every complete job (same config, code and checkpoint) and
# resumes a part-done one after its last finished episode. Logs and locks stay behind.
SWEEP ?= table3
sweep-save:
	rm -rf checkpoints/sweeps/$(SWEEP) && mkdir -p checkpoints/sweeps/$(SWEEP)
	cd multirun/$(SWEEP) && find . -type f ! -name .run.lock ! -name '*.log' -print0 | \
	  xargs -0 -r cp --parents -t $(CURDIR)/checkpoints/sweeps/$(SWEEP)
	@du -sh checkpoints/sweeps/$(SWEEP)
sweep-restore:
	mkdir -p multirun/$(SWEEP) && cp -a checkpoints/sweeps/$(SWEEP)/. multirun/$(SWEEP)/

clean:
	rm -rf $(VENV) .pytest_cache outputs multirun
