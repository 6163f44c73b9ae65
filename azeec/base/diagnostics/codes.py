"""The table of diagnostics: each code with its severity and title (the heading of its
section in docs/diagnostics.md), then each message under it, a template of named fields
with its hint. A message is the constructor of its diagnostic:

    diag.unknown_rule(expr.span, name=name, hint=did_you_mean(name, rules))   # azeec.data.suggestions

Text and JSON are rendered from what it returns, in render.py.
"""
from __future__ import annotations

from azeec.base.diagnostics import Code, Message, Severity

ERROR, WARNING, INTERNAL = Severity.ERROR, Severity.WARNING, Severity.INTERNAL

E001 = Code("E001", ERROR, "unexpected character or token")
unexpected_token = Message(E001, "unexpected {found}")
unexpected_character = Message(E001, "unexpected character {char!r}")
typographic_quote = Message(E001, "unexpected character {char!r}",
                            hint="this is a typographic quote, as word processors write it; AZee quotes "
                                 "names with the straight apostrophe ' (as in 'smile) and strings with \"")

E002 = Code("E002", ERROR, "the file ends in the middle of an expression")
unexpected_end = Message(E002, "the file ends in the middle of an expression")

E003 = Code("E003", ERROR, "inconsistent indentation (vertical notation)")
bad_indentation = Message(E003, "this line's indentation does not match any enclosing line",
                          hint="indent by the same amount as a line above it")
indented_first_line = Message(E003, "the first line of a file must not be indented")

E004 = Code("E004", ERROR, "a value with indented lines under it")
lines_under_value = Message(E004, "{what} cannot have indented lines under it",
                            hint="indent arguments under a rule (:name) or an operator")

E005 = Code("E005", ERROR, "a named argument with more than one value")
named_argument_values = Message(E005, "the named argument '{name} takes exactly one value, found {found}",
                                hint="put each value under its own 'name line")

E006 = Code("E006", ERROR, "a malformed definition in a template file")
definition_name_expected = Message(E006, "expected the name of a rule definition, found {found}",
                                   hint="a definition is a name line followed by `azop`")
definition_without_azop = Message(E006, "the definition of {head} needs `azop` on the next line")

E007 = Code("E007", ERROR, "nesting too deep")
nesting_too_deep = Message(E007, "this expression nests more than {limit:,} levels deep",
                           hint="split it into several utterances or rules; docs/diagnostics.md lists "
                                "azeec's limits")
nests_too_deeply = Message(E007, "the input nests too deeply for azeec")

E008 = Code("E008", ERROR, "file too large")
file_too_large = Message(E008, "{label} is larger than {size}")
avatar_part_too_large = Message(E008, "{source}: {message}",
                                hint="an avatar with its buffers and images is at most {limit} MB")

E009 = Code("E009", ERROR, "out of memory")
out_of_memory = Message(E009, "azeec ran out of memory on this input",
                        hint="split it into several files; docs/diagnostics.md lists azeec's limits")
out_of_memory_serving = Message(E009, "azeec ran out of memory on this input")   # as `azeec view` says it

E010 = Code("E010", ERROR, "a named argument outside a rule (vertical notation)")
named_argument_outside = Message(E010, "the named argument '{name} is not under a rule or operator",
                                 hint="indent it under the rule it belongs to")

E011 = Code("E011", ERROR, "a template variable in an utterance")
template_variable = Message(E011, "{written} is a template variable: templates match utterances, they are not "
                            "utterances",
                            hint="write the sign or rule it stands for, e.g. :tens-units(:five, :two) "
                                 "instead of ?info")

E012 = Code("E012", ERROR, "a file that cannot be written in the other notation")
fmt_name_not_spelt = Message(E012, "this file cannot be written in the {to} notation without "
                             "changing it: {written} cannot be spelt there")
fmt_changes_tree = Message(E012, "this file cannot be written in the {to} notation without "
                           "changing it")
fmt_reparse_fails = Message(E012, "this file cannot be written in the {to} notation without "
                            "changing it: {message} in the text it would give")
fmt_token_reads_differently = Message(E012, "this file cannot be written in the {to} notation without "
                                      "changing it: {token} reads differently there")

E013 = Code("E013", ERROR, "nothing to animate")
nothing_to_animate = Message(E013, "nothing to animate: the file holds no utterance ({why})",
                             hint="write an utterance, such as big-threatening(hot())")

E101 = Code("E101", ERROR, "unknown rule")
unknown_rule = Message(E101, "unknown rule {name}")

E102 = Code("E102", ERROR, "a required argument is missing")
missing_variadic = Message(E102, "{rule} needs at least one {param}",
                           hint="expected {signature}")
missing_argument = Message(E102, "{rule} needs its argument {param}",
                           hint="expected {signature}")

E103 = Code("E103", ERROR, "unknown named argument")
unknown_parameter = Message(E103, "{rule} has no parameter {arg}")

E104 = Code("E104", ERROR, "too many arguments")
nothing_with_arguments = Message(E104, "nothing takes no arguments")
too_many_arguments = Message(E104, "{rule} takes {expected} argument{plural}, given {given}: {arguments}",
                             hint="expected {signature}")

E105 = Code("E105", ERROR, "the wrong kind of value")
weight_not_number = Message(E105, "a morph weight must be a number, found {found}")
point_expected = Message(E105, "'{param} takes a point of the signing space (^Rssp, ^Lssp, ^Cssp or a name), "
                         "found {found}")
cstr_item_not_constraint = Message(E105, "cstr holds constraints (morph ...), found {found}")
key_item_not_constraint = Message(E105, "key holds constraints (cstr ...), found {found}")
score_expected_found = Message(E105, "{what} must be a score (a sign or a rule), found {found}")
score_expected = Message(E105, "{written} is given where a score (a sign or a rule) is expected")
item_not_constraint = Message(E105, "{where} holds constraints (morph ...), found {found}")

E106 = Code("E106", ERROR, "unknown morph")
unknown_morph = Message(E106, "unknown morph '{morph}")
unknown_morph_listed = Message(E106, "unknown morph '{morph}",
                               hint="`azeec morphs` lists the morph set")

E107 = Code("E107", ERROR, "rules that expand into each other forever")
rule_cycle = Message(E107, "these rules expand into each other forever: {cycle}",
                     hint="a rule cannot use itself, directly or through other rules")

E108 = Code("E108", ERROR, "unknown reference")
unknown_reference = Message(E108, "nothing is called ^{ref} here")

E109 = Code("E109", ERROR, "malformed sync, key, hold or series")
empty_sync = Message(E109, "sync needs at least one named block")
malformed_boundary_spec = Message(E109, "malformed boundary spec '{spec}",
                                  hint="write 'LABEL:start:OFFSET or 'LABEL:end:OFFSET, e.g. 'SIG:start:-.25")
boundary_not_earlier = Message(E109, "boundary spec '{spec} refers to {label}, which is not an earlier block "
                               "of this sync")
hold_arguments = Message(E109, "hold takes one duration in seconds",
                         hint="write: hold .1")
hold_duration = Message(E109, "the duration after hold must be a positive number of seconds")
series_arguments = Message(E109, "series takes the items (a variadic parameter) and 'gap SECONDS",
                           hint="write: series ^item 'gap .15")
series_gap = Message(E109, "'gap takes a number of seconds, 0 or more")
key_duration = Message(E109, "the duration after key must be a positive number of seconds")
key_option_without_value = Message(E109, "key option '{option} needs a value")
block_without_score = Message(E109, "block '{label} has no score after it")
block_name_expected = Message(E109, "sync expects a block name ('NAME), found {found}",
                              hint="write 'LABEL, then the block's score")
boundary_offset_not_number = Message(E109, "the offset in '{spec} is not a number")
unknown_key_option = Message(E109, "key has no option '{option}")
key_option_twice = Message(E109, "key option '{option} is given twice")
block_named_twice = Message(E109, "block {label} is named twice in this sync")
timing_without_block = Message(E109, "'{keyword} must follow a block")
timing_without_specs = Message(E109, "'{keyword} needs {count} boundary spec{plural} like 'SIG:start:-.25")
block_timed_twice = Message(E109, "block {label} is timed twice",
                            hint="give each block one 'start/end, 'start or 'end")
block_ends_before_start = Message(E109, "block {label} would end {seconds:g} s before it starts")
motion_not_name = Message(E109, "'motion takes a motion template name ('bell)")
bad_key_option = Message(E109, "'{name} takes {what}")

E110 = Code("E110", ERROR, "an argument given twice")
duplicate_argument = Message(E110, "argument {arg} of {rule} is given twice")

E111 = Code("E111", ERROR, "weight outside the morph's range")
weight_out_of_range = Message(E111, "weight {weight:g} is outside morph {canonical}'s range [-{high:g}, {high:g}]",
                              hint="a weight is a fraction of the full action unit")
weight_out_of_unit_range = Message(E111, "weight {weight:g} is outside {morph}'s range [-1, 1]",
                                   hint="a weight is a fraction of the full action unit")

E112 = Code("E112", ERROR, "a lexical sign given more than a placement")
sign_with_arguments = Message(E112, "{sign} is a lexical sign: it takes at most a placement (a point)",
                              hint="write {sign}() or {sign}(^Rssp)")
placement_not_point_found = Message(E112, "the placement of the sign {sign} must be a point of the signing "
                                    "space (^Rssp, ^Lssp, ^Cssp or a name), found {found}")
placement_not_point = Message(E112, "the placement of the sign {sign} must be a point of the signing space "
                              "(^Rssp, ^Lssp, ^Cssp or a name)")

E113 = Code("E113", ERROR, "malformed morph")
morph_arguments = Message(E113, "morph takes a morph id and a weight",
                          hint="write: morph 'AU12 .6")
morph_id_expected = Message(E113, "morph expects a morph id ('AU12), found {found}")

E114 = Code("E114", ERROR, "unknown motion template")
unknown_motion = Message(E114, "unknown motion template '{name}")

E115 = Code("E115", ERROR, "azop in an utterance")
azop_in_utterance = Message(E115, "azop defines a rule and may only open a definition in a template file")

E116 = Code("E116", ERROR, "expansion budget exceeded")
too_many_samples = Message(E116, "--sample {fps:g} over {duration:g} s of {morphs} morphs would make "
                           "{samples:,.0f} samples, more than {limit:,}",
                           hint="sample fewer frames per second, or leave out --sample (exact "
                                "CUBICSPLINE curves)")
too_many_constraints = Message(E116, "this input expands into too much work: more than {limit:,} constraints "
                               "gathered by cstr",
                               hint="nest fewer rules inside each other; docs/diagnostics.md lists "
                                    "azeec's limits")
too_many_placements = Message(E116, "this input expands into too much work: more than {limit:,} block "
                              "placements in nested syncs",
                              hint="nest fewer rules inside each other; docs/diagnostics.md lists "
                                   "azeec's limits")
too_many_swings = Message(E116, "this input expands into too much work: more than {limit:,} oscillation cycles "
                          "or turns (this {template} key of {duration:g} s adds its share)",
                          hint="use a longer 'period or shorter keys; docs/diagnostics.md lists azeec's "
                               "limits")

E117 = Code("E117", ERROR, "a time out of range")
time_out_of_range = Message(E117, "this utterance reaches a time of {time:.6g} s, beyond azeec's limit of "
                            "{limit:g} s",
                            hint="durations and offsets are in seconds; check for a very large number")
animation_too_long = Message(E117, "the animation would last {duration:.6g} s, longer than azeec's limit of "
                             "{limit:g} s",
                             hint="split the utterances into several files")

E118 = Code("E118", ERROR, "a number that is not finite would reach the file")
not_finite = Message(E118, "{what} in the animation is not a finite number; no file is written")

W101 = Code("W101", WARNING, "unknown sign")
unknown_sign = Message(W101, "unknown sign {name}: played as a lexical sign of {seconds:g} s")

W102 = Code("W102", WARNING, "manual constraint not animated")
manual_constraint_kept = Message(W102, "the {operator} constraint is kept in the score, but azeec animates "
                                 "the face only")

W103 = Code("W103", WARNING, "a hand, body, head or eye morph")
skeletal_morph_kept = Message(W103, "'{written} is a {region} morph: it is kept in the score, but azeec "
                              "animates the face only")

W104 = Code("W104", WARNING, "two glosses of a lexicon fold to the same spelling")
glosses_fold_together = Message(W104, "the glosses {mine} and {gloss} are the same once case and accents are "
                                "folded ({key}): a lookup of any other spelling finds {gloss}",
                                hint="give one of them another gloss, or keep one entry")

W201 = Code("W201", WARNING, "a morph's summed weight is clamped")
clamped = Message(W201, "morph {morph} sums to {raw:.2f} at {at:.2f} s and is clamped to {bound:g} from "
                  "{start:.2f} s to {end:.2f} s; rules: {rules}",
                  hint="lower a weight, or give the morph another combination policy in {combine_file}")

W202 = Code("W202", WARNING, "one contribution overrides another")
more_overrides_not_shown = Message(W202, "morph {morph}: more contributions set aside; not shown",
                                   hint="policies and priorities are set in {combine_file}")
overridden = Message(W202, "morph {morph}: {rule} ({origin}) overrides {rule2} ({origin2}) from {start:.2f} s "
                     "to {end:.2f} s; {how}",
                     hint="policies and priorities are set in {combine_file}")

W203 = Code("W203", WARNING, "a face block too short to show")
face_block_too_short = Message(W203, "face block {label} of {rule} lasts {ms:.3g} ms, too short to show; it is "
                               "left out",
                               hint="give the block at least two frames (34 ms)")

E301 = Code("E301", ERROR, "a file cannot be read")
cannot_read = Message(E301, "cannot read {label}: {why}")
not_a_file = Message(E301, "cannot read {label}: it is {kind}")
avatar_folder_unreadable = Message(E301, "cannot open the folder of avatar {path}: {strerror}")

E302 = Code("E302", ERROR, "a file is not UTF-8")
not_utf8 = Message(E302, "{label} is not UTF-8 text (byte {start})",
                   hint="save the file as UTF-8")

E303 = Code("E303", ERROR, "refusing to write over an input")
refused = Message(E303, "{why}", verbatim=True)
overwrite_input = Message(E303, "refusing to write over an input file: {output}", verbatim=True)

E304 = Code("E304", ERROR, "the output cannot be written")
cannot_write = Message(E304, "cannot write {path}: {why}", verbatim=True)

E305 = Code("E305", ERROR, "plotting needs matplotlib")
no_matplotlib = Message(E305, "plotting needs matplotlib ({why})", hint="pip install 'azeec[plot]'",
                        verbatim=True)

E306 = Code("E306", ERROR, "the page cannot be served on that port")
port_taken = Message(E306, "cannot serve on 127.0.0.1:{port}: {why}", verbatim=True)

E307 = Code("E307", ERROR, "the standard output cannot be written")
stdout_failed = Message(E307, "cannot write the standard output: {why}", verbatim=True)

E308 = Code("E308", ERROR, "two inputs would write one output")
outputs_collide = Message(E308, "{input} would write {output}, which {first} writes too",
                          hint="compile them into different folders, or rename one")
input_twice = Message(E308, "{input} is given twice (inputs {first} and {second})", hint="give each input once")
same_input = Message(E308, "{input} is the same file as {earlier} (inputs {first} and {second})",
                     hint="give each input once")

E309 = Code("E309", ERROR, "several inputs need an output folder")
one_file_for_many = Message(E309, "{option} {output} names one file, but {count} inputs are given",
                            hint="give a folder: {option} DIR/")

E310 = Code("E310", ERROR, "unknown profile")
unknown_profile = Message(E310, "unknown profile {name!r}")

E311 = Code("E311", ERROR, "a profile file cannot be read")
profile_unreadable = Message(E311, "{message}")

E312 = Code("E312", ERROR, "a malformed profile file")
profile_problem = Message(E312, "{source}: {message}",
                          hint="see docs/avatars.md for the profile format")
bad_joint = Message(E312, "{profile_file}: [joints] {bone} = {value!r}: expected head, neck or eye = a node "
                    "name or a list of node names",
                    hint="see docs/avatars.md for the profile format")
unknown_profile_key = Message(E312, "unknown key {key!r} in {what}",
                              hint="{suggestion}; see docs/avatars.md for the profile format")

E401 = Code("E401", ERROR, "a malformed morph set")
morph_id_twice = Message(E401, "a morph id is listed twice")
malformed_morph_set = Message(E401, "malformed morph set: {exc}")
unknown_antagonist = Message(E401, "morph {morph}'s antagonist {antagonist} is not in the set")
malformed_correctives = Message(E401, "malformed correctives: {exc}")
malformed_morph_entry = Message(E401, "malformed morph entry {entry!r}: {exc}")
carried_and_animated = Message(E401, "carried morph {name} is also a morph of the set")
corrective_needs_morphs = Message(E401, "corrective {name!r} needs two or more morphs of the set{unknown}")

E402 = Code("E402", ERROR, "a malformed rule definition")
definition_without_body = Message(E402, "the definition of {definition} has no body")
azop_body_not_last = Message(E402, "the last item of azop must be the body")
parameter_twice = Message(E402, "{definition} declares a parameter twice")
variadic_not_last = Message(E402, "the variadic parameter of {definition} must come last")
native_redefined = Message(E402, "{rule} is a native operator and cannot be redefined")
parameter_name_expected = Message(E402, "expected a parameter name ('name) in azop, found {found}")
two_variadic_parameters = Message(E402, "{definition} has two variadic parameters")
parameter_without_default = Message(E402, "parameter '{param} needs 'nodefault, 'variadic or a "
                                    "default value")

E403 = Code("E403", ERROR, "a malformed lexicon")
lexicon_without_signs = Message(E403, "the lexicon has no [signs] table, so it adds no sign",
                                hint="start the entries with a line [signs], then write gloss = seconds")
signs_not_a_table = Message(E403, "the lexicon needs a [signs] table")
atoms_not_a_table = Message(E403, "[atoms] maps dotted atoms to glosses, e.g. \"nb-5\" = \"five\"")
bad_sign_duration = Message(E403, "sign {gloss!r} needs a duration in seconds between 0 and 60",
                            hint="write {gloss} = 0.8")
atom_of_unknown_sign = Message(E403, "atom .{atom} stands for {gloss}, which is not a sign of the lexicon")
malformed_lexicon_toml = Message(E403, "malformed TOML: {why}")
unknown_lexicon_key = Message(E403, "unknown key {key!r} in {what}", hint="{suggestion}")

E404 = Code("E404", ERROR, "a malformed combination file")
groups_not_tables = Message(E404, "[group.NAME] tables expected")
bad_priority_table = Message(E404, "[priority] maps rule names to finite numbers")
group_without_morphs = Message(E404, "group {name} needs a list of morphs")
unknown_combination_policy = Message(E404, "unknown combination policy {policy!r} for {group}",
                                     hint="expected one of {policies}")
priority_unknown_rule = Message(E404, "[priority] names {rule}, which is not a rule")
group_unknown_morph = Message(E404, "group {name} lists {written!r}, which is not a morph")
morph_two_groups = Message(E404, "morph {morph} is in two groups ({group}, {group2})")
malformed_combine_toml = Message(E404, "malformed TOML: {why}")
unknown_combine_key = Message(E404, "unknown key {key!r} in {what}", hint="{suggestion}")

E405 = Code("E405", ERROR, "a malformed motion template")
bad_motion_template = Message(E405, "{problem}")
unknown_motion_key = Message(E405, "unknown key {key!r} in {what}", hint="{suggestion}")

E501 = Code("E501", ERROR, "not a readable glTF file")
not_gltf = Message(E501, "{source} is not a readable glTF file: {why}")
bin_chunk_too_short = Message(E501, "{source}: the binary chunk is shorter than buffer 0")
buffer_shorter_than_declared = Message(E501, "{source}: buffer {buffer} holds {size} bytes, byteLength says {need}")
view_of_missing_buffer = Message(E501, "{source}: a bufferView names buffer {buffer}, which does not exist")
image_type_unknown = Message(E501, "{source}: image {index} ({uri!r}) has no known type")
buffer_without_data = Message(E501, "{source}: buffer {buffer} has no uri and no GLB chunk")

E502 = Code("E502", ERROR, "a URI is refused or unreadable")
refusing_uri = Message(E502, "{source}: refusing {what} URI {uri!r}: {refuse}",
                       hint="keep buffers and images next to the .gltf, or pack it as a .glb")
malformed_data_uri = Message(E502, "{source}: {what} has a malformed data URI ({exc})")
cannot_read_uri = Message(E502, "{source}: cannot read {what} {uri!r}: {why}")
refusing_uri_at = Message(E502, "{source}: refusing {kind} {index} URI {uri}: {why}",
                          hint="keep buffers and images next to the .gltf, or pack it as a .glb")
avatar_part_unreadable = Message(E502, "{source}: {message}")

E503 = Code("E503", ERROR, "malformed GLB container")
malformed_glb = Message(E503, "{source}: malformed GLB: {why}",
                        hint="re-export the avatar; lengths written in a .glb must match the file")

E504 = Code("E504", ERROR, "a declared length or range does not fit")
gltf_range_problem = Message(E504, "{source}: {message}")
more_problems_not_shown = Message(E504, "{source}: more problems not shown")

E505 = Code("E505", ERROR, "a glTF field of the wrong JSON type")
gltf_wrong_type = Message(E505, "{source}: {where} must be {what}, not {found}",
                          hint="re-export the avatar; its JSON does not follow the glTF schema")

W301 = Code("W301", WARNING, "the avatar has no target for a morph")
no_target = Message(W301, "{source} has no morph target for {morph} (profile {profile}){rules}; it will not move",
                    hint="map it in a --profile-file (see docs/avatars.md)")

W302 = Code("W302", WARNING, "a target's summed weight passes 1")
target_weight_passes_one = Message(W302, "target {target} of node {node} reaches {weight:.2f} at {at:.2f} s "
                                   "({rules}); viewers do not clamp morph weights",
                                   hint="lower a weight or a gain in the profile")

W303 = Code("W303", WARNING, "no target matches a profile")
no_target_matches = Message(W303, "no morph target of {source} matches a profile; nothing will move",
                            hint="run `azeec avatar-check` on the avatar; name your targets in a "
                                 "--profile-file")

W304 = Code("W304", WARNING, "the avatar has no joint for a head, neck or eye turn")
no_joint = Message(W304, "{source} has no {bone} joint (rig {rig}); the {bone} turns of {rules} will not move",
                   hint="name the joints in a --profile-file [joints] table (see docs/avatars.md)")

# Without a code: a usage error (exit 2, as argparse's) and a bug in azeec (exit 70).
USAGE = Code(None, ERROR, "usage error")
usage = Message(USAGE, "{message}", verbatim=True)
sample_with_cubic = Message(USAGE, "--sample writes LINEAR keys; it cannot be combined with --interpolation cubic")
INTERNAL_ERROR = Code(None, INTERNAL, "internal error")
internal = Message(INTERNAL_ERROR, "{kind}: {text}", verbatim=True)

CODES: dict[str, Code] = {c.code: c for c in globals().values() if isinstance(c, Code) and c.code}
MESSAGES: dict[str, Message] = {name: m for name, m in globals().items() if isinstance(m, Message)}
