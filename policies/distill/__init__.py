"""Distillation through data: an RL teacher's rollouts become a LeRobot dataset, and a student
that sees only onboard signals is trained from it by behaviour cloning, then DAgger.

* :mod:`policies.distill.rollout`: teacher- or student-driven episodes on ``SimRobot``, recorded
  through the ordinary :class:`~handroid_data.episode_writer.EpisodeWriter` (source ``policy``)
  with the teacher's labels on ``/teacher/joint_commands``;
* :mod:`policies.distill.student`: the student's configuration, its observation (one function for
  dataset windows and for a live robot), network, folder and controller;
* :mod:`policies.distill.training`: behaviour cloning from the dataset (through the fast window
  loader) and the DAgger rounds.
"""
