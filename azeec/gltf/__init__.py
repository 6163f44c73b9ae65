"""glTF 2.0: the container (a .glb or .gltf read into one Document: its JSON and one
buffer; GLB chunks, the URI policy, accessor decoding, and GLB writing), reading an
avatar (avatar, with safety's checks on untrusted JSON and ranges), reporting how a
profile maps onto it (avatar_check), and export, which binds the Timeline's keys to the
avatar's morph targets and joints and writes the .glb/.gltf.
"""
