"""Imitation learning on the planner's own decisions: planner key points and DAgger.

See docs/design.md#planner-key-points and docs/design.md#dagger.

- :mod:`~giwt.imitation.recording`: turn policies that record, at every key point DHbug
  declares, the star graph and the A* label (and the exploration policy);
- :mod:`~giwt.imitation.planner_data`: exploration rollouts on a dataset's maps, written
  as graph shards and merged into a dataset split by map;
- :mod:`~giwt.imitation.dagger`: one DAgger round, the trained policy rolled out and its
  key points labelled and aggregated with the earlier rounds'.
"""
