"""`azeec view`: a local page that plays a compile's result on the avatar, with the
score's blocks under it, and recompiles when a file it depends on is saved.

The boundary: session.py compiles through azeec.compiler and hands on what a user sees
(the .glb, the --emit-score document of azeec.pipeline.trace, diagnostics rendered by
azeec.base.diagnostics); watch.py notices saves; server.py serves the page on 127.0.0.1;
page.py writes the page, served or as one self-contained file (--static). The page
itself (static/) is plain ES modules on a vendored three.js bundle: no network needed.
"""
