"""What the RL recipes share: the training loop and the parts it is built from.

The components elsewhere in the package (``envs``, ``modules``, ``objectives``, ``transfer``)
never see a config object; this subpackage is the recipes' side of the package, the one
place that reads a run config (the keys of ``recipes/multigoal_reacher.yaml``). Recipes
never import each other: what two entry points (the reacher, Meta-World and transfer
recipes, the benchmarks) share lives here.

Modules:

- :mod:`~acsf_torchrl.training.loop`: ``train`` (collect -> extend -> sample -> update ->
  log, evaluate, checkpoint, resume) and ``run`` (the configured agents, learning curves);
- :mod:`~acsf_torchrl.training.collection`: the loop's collector, in this process or over
  ``collector.num_workers`` worker processes (``MultiSyncCollector``), and its devices;
- :mod:`~acsf_torchrl.training.agent`: ``TaskSetup`` (what an env family gives the loop),
  ``make_agent_and_loss`` (SF-SAC or SAC), the replay buffer, ``get_device``;
- :mod:`~acsf_torchrl.training.relabel`: goal relabelling of replay batches (a goal set, or
  goals the agent reached: TorchRL's ``HERReplayBuffer``);
- :mod:`~acsf_torchrl.training.features`: phi / w pretrained, loaded and scaled for a run;
- :mod:`~acsf_torchrl.training.run_state`: a run's checkpoint and the agent it rebuilds;
- :mod:`~acsf_torchrl.training.config`: config checks, the run record, the resume check;
- :mod:`~acsf_torchrl.training.guards`: NaN / infinity checks that stop a run;
- :mod:`~acsf_torchrl.training.soft_update`: the critic-target update (``FastSoftUpdate``);
- :mod:`~acsf_torchrl.training.records`: logger, ``eval.csv``, learning-curve plots.

The evaluation protocol itself is :func:`acsf_torchrl.evaluation.evaluate_episodes`.
"""
