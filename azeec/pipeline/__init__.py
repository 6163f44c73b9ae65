"""The pipeline proper, from a syntax tree to key frames: resolve expands rule
applications into a score of timed blocks (score); motion gives each face block its
ramps and links intermediate blocks; curves combines every morph's contributions into a
weight curve (curves_reference is its slow, obviously correct twin for tests); schedule
builds the Timeline of curves and head/eye channels (joints); keys places animation
keys on it; trace writes the score as JSON (--emit-score). No file output, no glTF.
"""
