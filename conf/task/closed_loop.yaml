# @package _global_
# Closed-loop task (paper §VII-A, Table III; mind/tasks/closed_loop.py):
#   python evaluate.py task=closed_loop planner=aime data=av2 data.root=../shared/av2_samples scenario=<scenario_id>
#   python evaluate.py task=closed_loop planner=mb_cp data=synthetic scenario=3 render=true
# Writes metrics.json (sim/... driving metrics, scenario, planner) into the run dir; render=true adds
# episode.gif and speed_accel.png. This file sits at the global package because it adds the
# top-level keys `scenario`, `render`, `data.root` and the two simulation suites `sim.av2`
# (AV2 scenarios; swap with `sim@sim.av2=av2_reactive`) and `sim.synthetic` (generated scenes).
# The planner's ego footprint offset (planner.optim.ilqr.costs.ego_offset_m) is set per episode from
# the simulation suite that runs it (its config.ego_box_offset_m: 1.4 m on AV2, whose logs place the
# ego at its rear axle; 0.0 on synthetic scenes), in mind/tasks/closed_loop.py, so an alias that falls
# back to its synthetic stand-in gets the synthetic offset; change it through the sim config.
defaults:
  - /sim@sim.av2: av2_demos
  - /sim@sim.synthetic: synthetic
  - _self_

# the planners' network (model=planner, checkpoints/README.md): AIME's trees of a hundred and more
# predicted scenes per cycle cost a fraction of model=cpu's
ckpt_path: ${paths.root_dir}/checkpoints/mind_planner.ckpt
# AV2 scenario id, synthetic seed, or an alias of task.aliases
scenario: null
render: false
data:
  # AV2 data root searched in every split (flat folders too); the DataModule's root by default
  root: ${oc.select:data.av2.root,null}

task:
  name: closed_loop
  runner:
    _target_: mind.tasks.closed_loop.run
    _partial_: true
  # episodes of an alias with suite: true (Table III's synthetic suite)
  num_episodes: 100
  # sim/score = avgSpd (m/s) - this x collision share - rmsAcc (m/s^2), what every tuning study maximises:
  # one collision in 100 episodes costs as much as 1 m/s of average speed, so a planner is ranked on its
  # collisions first and on speed among equals, as Table III ranks them. Declared at 1463967 for
  # every planner before the studies ran again (README "Tuning procedure"); the studies up to e8036fb
  # maximised it with 10, which priced a collision in 100 episodes at 0.1 m/s and chose speed-seeking
  # weights (results/analysis/weights_and_trees/README.md)
  score_collision_penalty: 100.0
  num_threads: null
  progress: false
  # Table III scenarios: the AV2 sample when data=av2 and the root holds it, else the synthetic seed.
  # Scen. I-III are three of the four public MIND demo scenarios in ../shared/av2_samples:
  #   scen1 24520ce8 (miami): dense intersection, several vehicles meet, slow ego (4 m/s target)
  #   scen2 624a047f (austin): two-way intersection entry with crossing pedestrians, ego from standstill
  #   scen3 08a8b0c9 (pittsburgh): ego turns through an intersection at ~5 m/s with oncoming traffic
  # f4eaa49a (washington-dc) is left out: its ego waits in a queue of 97 vehicles and stops, so the
  # episode measures car following rather than the intention / right-of-way inference of Table III.
  # synthetic seeds >= 3,000,000 are outside every training/validation/test seed range
  aliases:
    scen1: {av2: 24520ce8-038f-4e5e-a455-8c06877504ab, synthetic_seed: 3000101, kind: intersection}
    scen2: {av2: 624a047f-598b-4d2f-ba4b-27e6699896dc, synthetic_seed: 3000102, kind: intersection}
    scen3: {av2: 08a8b0c9-f93f-4ade-bcaa-e5348aeca381, synthetic_seed: 3000103, kind: intersection}
    suite: {suite: true, first_seed: 3000000, kind: intersection}
    # Table III's second suite: the first task.num_episodes seeds from 3,100,000 whose ego is handed over
    # at <= 5 m/s, as on the AV2 scenarios (0.1 / 1.6 / 4.7 m/s), so the ego has to catch up or yield
    suite_slow: {suite: true, first_seed: 3100000, kind: intersection, max_handover_speed_mps: 5.0}
    # settings are chosen on these (experiment=tune_aime, weight studies), apart from the suite's seeds
    tune: {suite: true, first_seed: 3500000, kind: intersection}
    # tune episodes whose ego starts slow, as on the AV2 scenarios (hand-over 0.1 / 1.6 / 4.7 m/s):
    # the first task.num_episodes seeds from 3,600,000 with an ego at <= 5 m/s at the hand-over
    # (about 1 in 10; the `tune` seeds hand over at a median 7.1 m/s)
    tune_slow: {suite: true, first_seed: 3600000, kind: intersection, max_handover_speed_mps: 5.0}
    # both kinds of tune episodes, task.num_episodes of each, as Table III has both kinds of suite
    tune_both: {parts: [tune, tune_slow]}
    # a tuning study's best trials scored again on other tuning seeds (python -m mind.tasks.rescore):
    # from 3,550,000 and, slow hand-overs, from 3,650,000, apart from every seed a study's trials ran
    rescore: {suite: true, first_seed: 3550000, kind: intersection}
    rescore_slow: {suite: true, first_seed: 3650000, kind: intersection, max_handover_speed_mps: 5.0}
    rescore_both: {parts: [rescore, rescore_slow]}
