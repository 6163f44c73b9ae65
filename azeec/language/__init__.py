"""The language: AZee text in both notations (grammar/*.lark) read by parse into one
syntax tree (syntax) with a source span on every node, built as lark reduces (build)
or, for the functional notation lark would accept, by a quicker reader of the same tree
(reader); and fmt, which prints that tree back in either notation (printers), its comments kept
where they were written (comments). It knows the shape of AZee, not what any rule means.
"""
