"""Make dependency files (`--depfile FILE`, `-MD`): a rule saying an output depends on every
file its compile read, and an empty rule for each of those files but the input (as gcc -MP
writes), so a rules file that is deleted makes its dependents rebuild rather than stop make.

Names are written as the user gave them (relative stays relative), escaped for Make: a
space, a tab, `#`, `:` and the wildcards `* ? [ ]` with a backslash (and `%` in a target, where
it would make a pattern rule), `$` as `$$`, a leading `~` as `./~`. A name with
a line break cannot be written in a Makefile at all (`unwritable`). The built-in templates,
morph sets and bust are not listed: they change only with azeec itself (gcc's -MMD leaves out
system headers the same way); a Makefile depends on the azeec it runs for that.
"""
from __future__ import annotations

_ESCAPED = {" ": "\\ ", "\t": "\\\t", "#": "\\#", ":": "\\:", "*": "\\*", "?": "\\?", "[": "\\[",
            "]": "\\]", "$": "$$"}
_IN_TARGET = {**_ESCAPED, "%": "\\%"}


def escaped(name: str, target: bool = False) -> str:
    """One file name as Make reads it in a rule: a backslash before a special character
    (and the backslashes just before it doubled, so they stay themselves)."""
    table = _IN_TARGET if target else _ESCAPED
    out: list[str] = []
    for i, ch in enumerate(name):
        if ch in table and ch != "$":
            out.append("\\" * (i - len(name[:i].rstrip("\\"))))
        out.append(table.get(ch, ch))
    text = "".join(out) + "\\" * (len(name) - len(name.rstrip("\\")))   # a last backslash must not escape the gap
    return "./" + text if text.startswith("~") else text   # ~ at the start is a home folder to Make


def unwritable(names: list[str]) -> str | None:
    """A name Make cannot hold (a line break in it), if there is one."""
    return next((name for name in names if "\n" in name or "\r" in name), None)


def rules(entries: list[tuple[list[str], list[str]]]) -> str:
    """The depfile's text: for each (targets, prerequisites), `targets: prerequisites`, the
    input first; then one empty rule per prerequisite that is not an input."""
    text: list[str] = []
    inputs = {prerequisites[0] for _, prerequisites in entries if prerequisites}
    phony: dict[str, None] = {}
    for targets, prerequisites in entries:
        text.append(" ".join(escaped(t, target=True) for t in targets) + ":"
                    + "".join(f" \\\n  {escaped(p)}" for p in prerequisites) + "\n")
        phony.update((p, None) for p in prerequisites if p not in inputs)
    text += [f"\n{escaped(p, target=True)}:\n" for p in phony]
    return "".join(text)
