"""'Did you mean' hints: the known names nearest to a misspelt one.

Nearness is difflib's (SequenceMatcher's ratio, get_close_matches' cutoffs and order), but
a file can misspell thousands of names against the same lexicon, and difflib scores every
candidate in Python (~0.3 ms per query over azeec's 160 rules and signs). So each set of
candidates is indexed once (`Names`): a matrix of each candidate's letter counts gives, in
one numpy step, the bound difflib's quick_ratio puts on every ratio; candidates are taken
best bound first, a longest common subsequence (a tighter bound, a few integer operations)
passes over those that cannot rank, and only the rest are scored, by difflib itself. Same
answers, 5-30x sooner; a name asked again is answered from a table.
"""
from __future__ import annotations

import functools

import numpy as np

from azeec.base.diagnostics import fold

SLACK = 1e-9        # the bound is only a filter: difflib's ratio decides at the cutoff itself
LOWEST = 0.5        # the lowest cutoff `nearest` asks for: each query is scored once, at it
MEMO = 4096         # answers kept per set of candidates (a long `azeec view` session)


class _Matcher:
    """difflib's ratio of a word against each of a fixed list of words, for those whose
    quick_ratio bound reaches a cutoff."""

    def __init__(self, words: list[str]):
        self.words = words
        letters = sorted({ch for w in words for ch in w})
        counts = np.zeros((len(words), len(letters)), dtype=np.float64)
        column = {ch: i for i, ch in enumerate(letters)}
        for row, word in enumerate(words):
            for ch in word:
                counts[row, column[ch]] += 1
        # quick_ratio's matches of a letter the word has k times, for every candidate at
        # once: row capped[ch] + k - 1 is min(each candidate's count of ch, k)
        self.most = {ch: int(counts[:, i].max()) for ch, i in column.items()}
        self.row = dict(zip(letters, np.cumsum([0] + [self.most[ch] for ch in letters[:-1]]).tolist()))
        self.capped = np.concatenate([np.minimum(counts[:, [column[ch]]].T, np.arange(1, self.most[ch] + 1)[:, None])
                                      for ch in letters]) if letters else np.zeros((0, len(words)))
        self.lengths = np.array([len(w) for w in words], dtype=np.float64)

    def best(self, word: str, n: int, cutoff: float) -> list[tuple[float, str]]:
        """The n highest (ratio, candidate) pairs with a ratio of at least `cutoff`, highest
        first: what get_close_matches ranks (its three tests come down to the ratio's, since
        ratio <= quick_ratio <= real_quick_ratio). Candidates are taken in the order of their
        quick_ratio, until the next one's is below the n-th ratio found; one whose longest
        common subsequence with the word cannot rank either is not scored."""
        if not self.words:
            return []
        times: dict[str, int] = {}
        for ch in word:
            if ch in self.most:
                times[ch] = times.get(ch, 0) + 1
        rows = [self.row[ch] + min(k, self.most[ch]) - 1 for ch, k in times.items()]
        shared = self.capped[rows].sum(axis=0) if rows else np.zeros(len(self.words))   # quick_ratio's matches
        bound = 2.0 * shared / (self.lengths + len(word))
        passing = np.flatnonzero(bound >= cutoff - SLACK)
        if not len(passing):
            return []
        if len(passing) > 1:
            passing = passing[np.argsort(-bound[passing], kind="stable")]
        import difflib   # lazy: only a misspelt name needs it; 0.9 ms of each start (-X importtime)
        s = None
        found: list[tuple[float, str]] = []
        at = _positions(word)
        for i, most in zip(passing.tolist(), bound[passing].tolist()):
            if len(found) == n and most + SLACK < found[-1][0]:
                break                     # no candidate left can reach the n-th
            candidate = self.words[i]     # its matching blocks are a common subsequence of the two:
            longest = 2.0 * _common(candidate, at, len(word)) / (len(candidate) + len(word))
            if (longest, candidate) < (found[-1] if len(found) == n else (cutoff, "")):
                continue                  # too short a one to rank (ties rank by name, as difflib's)
            if s is None:
                s = difflib.SequenceMatcher(None, candidate, word)    # get_close_matches' seq2 is the word
            else:
                s.set_seq1(candidate)
            if (ratio := s.ratio()) >= cutoff:
                found.append((ratio, candidate))
                found.sort(reverse=True)
                del found[n:]
        return found


def _positions(word: str) -> dict[str, int]:
    """Each letter's positions in `word`, as the bits of an integer."""
    at: dict[str, int] = {}
    for i, ch in enumerate(word):
        at[ch] = at.get(ch, 0) | 1 << i
    return at


def _common(a: str, at: dict[str, int], width: int) -> int:
    """The length of the longest common subsequence of `a` and the word of `at` (of `width`
    letters), the bits of a row of its table at once (Allison and Dix, 1986): a bound on
    the letters difflib's matching blocks can share."""
    row = (1 << width) - 1
    for ch in a:
        hit = row & at.get(ch, 0)
        row = ((row + hit) | (row - hit)) & ((1 << width) - 1)
    return width - row.bit_count()


class Names:
    """One set of known names, indexed for `nearest`."""

    def __init__(self, candidates: frozenset[str]):
        self.pool = sorted(candidates)
        self.by_fold: dict[str, list[str]] = {}
        for c in self.pool:
            self.by_fold.setdefault(fold(c), []).append(c)
        self.lowered = {c.lower(): c for c in self.pool}
        matchers: dict[tuple[str, ...], _Matcher] = {}   # one per distinct list: lists alike share one

        def matcher(words) -> _Matcher:
            if tuple(words) not in matchers:
                matchers[tuple(words)] = _Matcher(list(words))
            return matchers[tuple(words)]
        self._pool, self._folded, self._lowered = matcher(self.pool), matcher(self.by_fold), matcher(self.lowered)
        self._memo: dict[tuple[str, int], list[str]] = {}

    def nearest(self, name: str, n: int = 3) -> list[str]:
        """Spellings that differ only in case or accents first (`âge` -> `age`, not `neige`),
        then the nearest by letters: get_close_matches of the folded name among the folded
        candidates (cutoff 0.75), of the name (0.6), else of the name in lower case (0.5)."""
        found = self._memo.get((name, n))
        if found is None:
            if len(self._memo) >= MEMO:
                self._memo.clear()
            found = self._memo[(name, n)] = self._nearest(name, n)
        return list(found)

    def _nearest(self, name: str, n: int) -> list[str]:
        ranked: dict[tuple[_Matcher, str], list[tuple[float, str]]] = {}

        def close(matcher: _Matcher, word: str, cutoff: float) -> list[str]:
            """get_close_matches(word, matcher's words, n, cutoff): the n best at the lowest
            cutoff, then those that reach this one (a prefix of them)."""
            if (matcher, word) not in ranked:
                ranked[matcher, word] = matcher.best(word, n, LOWEST)
            return [x for ratio, x in ranked[matcher, word] if ratio >= cutoff]

        key = fold(name)
        same = [c for c in self.by_fold.get(key, []) if c != name]
        folded = [c for k in close(self._folded, key, 0.75) for c in self.by_fold[k]]
        near = close(self._pool, name, 0.6)
        if not same + folded + near:
            near = [self.lowered[c] for c in close(self._lowered, name.lower(), 0.5)]
        return list(dict.fromkeys(same + folded + near))[:n]


@functools.lru_cache(maxsize=32)
def names(candidates: frozenset[str]) -> Names:
    return Names(candidates)


def nearest(name: str, candidates, n: int = 3) -> list[str]:
    """The closest known names, for 'did you mean' hints."""
    return names(frozenset(candidates)).nearest(name, n)


def did_you_mean(name: str, candidates, quote: str = "") -> str | None:
    close = nearest(name, candidates)
    if not close:
        return None
    return "did you mean " + " or ".join(f"{quote}{c}" for c in close) + "?"
