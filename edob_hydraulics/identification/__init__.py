"""
Plant identification from recorded bags: ``edob-sim identify BAG... --out DIR``.

Pure numerics (numpy), no rclpy: recordings (reading and refusing bags), numerics (the
zero-phase Savitzky-Golay differentiator, the exact recursions, least squares and
instrumental variables with Newey-West errors, golden section), hydraulic_fit (valve and
eqs. 2-6), load_fit (eq. 1's load, Bouc-Wen or Maxwell), identify (the whole, with its
validation), profile_yaml (profile.yaml), report (replay, REPORT.md, figures), excitation (a
multisine reference), cli (the subcommand's logic), errors.
"""
