"""The evaluation layer: the simulated-operator study of shared autonomy against direct
control (issue 7; thesis section 5) and the questionnaires of real studies.

One module per concept: :mod:`.placements` (seeded, reachable object placements per trial),
:mod:`.reach` (the IK checks behind them), :mod:`.operator` (the operator model and its TOML
config), :mod:`.direct_goals` (what a direct-mode operator must also command), :mod:`.trial`
(one trial), :mod:`.metrics` (aggregates), :mod:`.study` (the study, in worker processes),
:mod:`.report` (report.md, figures, results.json) and :mod:`.questionnaires` (SUS, the task
questionnaire). It sits above ``care_kb.control`` and below ``care_kb.cli``.
"""
