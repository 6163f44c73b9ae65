"""azeec: AZee -> glTF facial animation compiler.

The folders are the pipeline, each importing only those before it: base (diagnostics,
reading, writing, the cache) -> language (parse, syntax, fmt) -> data (the rule library,
morph set, profiles) -> pipeline (resolve, motion, curves, schedule, keys) -> gltf
(avatar, export) -> compiler (the library API: one call per compile) -> cli and view (the
commands). dev holds tools for tests and contact sheets. docs/architecture.md says what
each stage hands the next.
"""
__version__ = "0.2.0"
