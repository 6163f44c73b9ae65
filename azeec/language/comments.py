"""Comments: every `#` comment of a file, and the node each belongs to (the one it is
written above, or the one on its line), so `azeec fmt` keeps it there in either notation."""
from __future__ import annotations

from azeec.base.records import record


@record(eq=False, repr=False)
class Comment:
    """A `#` comment and where it is written."""
    line: int
    column: int
    text: str
    own_line: bool          # alone on its line (above what it describes), or after code
    blank_before: bool = False


def comments(text: str) -> list[Comment]:
    """Every `#` comment outside a string, with where it is."""
    found: list[Comment] = []
    lines = text.splitlines()
    for number, line in enumerate(lines, 1):
        quote = False
        for column, ch in enumerate(line, 1):
            if ch == '"' and (column == 1 or line[column - 2] != "\\"):
                quote = not quote
            elif ch == "#" and not quote:
                own = not line[:column - 1].strip()
                blank = own and number > 1 and not lines[number - 2].strip()
                found.append(Comment(number, column, line[column - 1:].rstrip(), own, blank))
                break
    return found


class Attached:
    """Comments by the node they belong to: above it (leading) or after it on its line."""

    def __init__(self, utterances, notes: list[Comment], text: str):
        self.leading: dict[int, list[Comment]] = {}
        self.trailing: dict[int, list[Comment]] = {}
        self.end: list[Comment] = []
        self.blank_before: set[int] = set()
        starts = []   # (line, column, order, node): every node and named argument, in reading order
        stack = [(u, True) for u in reversed(utterances)]
        order = 0
        tops = {id(u) for u in utterances}
        while stack:
            node, _ = stack.pop()
            starts.append((node.span.line, node.span.column, order, node))
            order += 1
            for arg in reversed(getattr(node, "args", ())):
                if arg.name is not None:
                    stack.append((arg.value, False))
                    starts.append((arg.span.line, arg.span.column, -order, arg))
                else:
                    stack.append((arg.value, False))
        starts.sort(key=lambda s: (s[0], s[1], s[2]))
        lines = text.splitlines()
        for node in utterances:
            line = node.span.line
            if line > 1 and not lines[line - 2].strip():
                self.blank_before.add(id(node))
        for note in notes:
            if note.own_line:
                after = next((s[3] for s in starts if (s[0], s[1]) > (note.line, note.column)), None)
                if after is None:
                    self.end.append(note)
                else:
                    self.leading.setdefault(id(after), []).append(note)
            else:
                on_line = [s[3] for s in starts if s[0] == note.line]
                before = [s[3] for s in starts if s[0] <= note.line]
                target = on_line[0] if on_line else (before[-1] if before else None)
                if target is None:
                    self.end.append(note)
                else:
                    self.trailing.setdefault(id(target), []).append(note)
        for node in utterances:
            notes_above = self.leading.get(id(node), [])
            if notes_above and notes_above[0].blank_before:
                self.blank_before.add(id(node))
            elif notes_above:
                self.blank_before.discard(id(node))
        self.tops = tops

    def above(self, node) -> list[str]:
        return [c.text for c in self.leading.get(id(node), [])]

    def after(self, node) -> str:
        return "".join("  " + c.text for c in self.trailing.get(id(node), []))

    def any_inside(self, node) -> bool:
        """Whether a comment belongs to something inside the node."""
        stack = [a.value for a in getattr(node, "args", ())]
        if any(id(a) in self.leading or id(a) in self.trailing for a in getattr(node, "args", ())):
            return True
        while stack:
            item = stack.pop()
            if id(item) in self.leading or id(item) in self.trailing:
                return True
            for arg in getattr(item, "args", ()):
                stack.append(arg.value)
                if id(arg) in self.leading or id(arg) in self.trailing:
                    return True
        return False


def code_of(line: str) -> str:
    """The line up to its `#` comment, if it has one outside a string."""
    out, quote = [], False
    for ch in line:
        if ch == '"':
            quote = not quote
        if ch == "#" and not quote:
            break
        out.append(ch)
    return "".join(out)
