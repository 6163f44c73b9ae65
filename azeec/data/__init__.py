"""The data azeec is given, read and checked once at load: the rule library (library:
templates/*.azee and the lexicon, checked into typed nodes by checker, the native
operators by natives), the morph set (morphset: morphsets/azee94.toml, its correctives),
avatar profiles (profiles) and the plan that maps them onto one avatar (plan), and what
the pipeline is parameterised by: motion templates (motions) and combination policies
(combine). Linguistics lives in the data files; this
package turns them into plain typed values and reports what is wrong with them.
"""
