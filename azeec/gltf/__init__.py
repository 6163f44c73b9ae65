"""glTF 2.0: reading an avatar (avatar, with safety's checks on untrusted JSON and
buffers), reporting how a profile maps onto it (avatar_check), and export, which binds
the Timeline's keys to the avatar's morph targets and joints and writes the .glb/.gltf.
"""
