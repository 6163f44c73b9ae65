"""The pipeline proper, from a syntax tree to key frames. resolve expands rule
applications into a Score of timed blocks (score; timing places syncs and series);
motion gives each face block its ramps (ramps: eases, ramps, envelopes) and links
intermediate blocks; combine says how contributions to one morph combine (sum, max,
priority); curves makes each morph's curve, with its antagonist and range, corrective
the products; schedule builds the Timeline of those curves and the head/eye channels
(joints); keys places animation keys on it (adaptive: the default LINEAR keys; bends:
where curves bend; tracks: the keys as sparse per-morph tracks; joint_keys: rotations);
trace writes the score as JSON (--emit-score). curves_reference is the
curve core's slow, obviously correct twin for tests; tolerances holds its epsilons.
No file output, no glTF.
"""
