#!/usr/bin/env python3
"""Check that every relative link and anchor in README.md and docs/*.md resolves.

Usage: python3 scripts/check-links.py [FILE.md ...]   (from anywhere; default README.md docs/*.md)

A link `[text](path)` or `![alt](path)` must name a file or folder that exists, relative to the
file holding it; `path#anchor` or `#anchor` must also name a heading of that Markdown file, by
GitHub's rule: lowercase, every character but letters, digits, spaces, '-' and '_' dropped, spaces
to '-', and a repeated heading gets '-1', '-2', ... Links inside code fences and inline code are
not links. Web links (http:, https:, mailto:) are not checked. Exits 1 if any link is broken.
"""
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LINK = re.compile(r'!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(([^()\s]+)(?:\s+"[^"]*")?\)')


def prose_lines(text):
    """(line number, line) of the lines outside code fences, inline code blanked."""
    fence = None
    for n, line in enumerate(text.split('\n'), 1):
        m = re.match(r'^\s*(```|~~~)', line)
        if m:
            if fence is None:
                fence = m.group(1)
            elif m.group(1) == fence:
                fence = None
            continue
        if fence is None:
            yield n, re.sub(r'`[^`]*`', lambda c: ' ' * len(c.group(0)), line)


def slug(heading):
    """GitHub's anchor of a heading's text."""
    text = re.sub(r'\[([^\]]*)\]\([^)]*\)', r'\1', heading)   # a link in a heading: its text
    text = text.replace('`', '').strip().lower()
    text = re.sub(r'[^\w\- ]', '', text)
    return text.replace(' ', '-')


def anchors(path, cache={}):
    if path not in cache:
        seen, found = {}, set()
        with open(path, encoding='utf-8') as f:
            text = f.read()
        fence = None
        for line in text.split('\n'):
            m = re.match(r'^\s*(```|~~~)', line)
            if m:
                fence = m.group(1) if fence is None else (None if m.group(1) == fence else fence)
                continue
            h = re.match(r'^#{1,6}\s+(.*?)\s*#*\s*$', line) if fence is None else None
            if h:
                base = slug(h.group(1))
                k = seen.get(base, 0)
                found.add(base if k == 0 else '%s-%d' % (base, k))
                seen[base] = k + 1
        cache[path] = found
    return cache[path]


def check(md):
    broken, count = [], 0
    with open(md, encoding='utf-8') as f:
        text = f.read()
    for n, line in prose_lines(text):
        for m in LINK.finditer(line):
            target = m.group(1)
            if re.match(r'^[a-z]+:', target):
                continue
            count += 1
            path, _, anchor = target.partition('#')
            dest = os.path.normpath(os.path.join(os.path.dirname(md), path)) if path else md
            where = '%s:%d: %s' % (os.path.relpath(md, ROOT), n, target)
            if not os.path.exists(dest):
                broken.append('%s: no such file %s' % (where, os.path.relpath(dest, ROOT)))
            elif anchor and dest.endswith('.md') and anchor not in anchors(dest):
                broken.append('%s: no heading #%s in %s' % (where, anchor, os.path.relpath(dest, ROOT)))
    return count, broken


def main(args):
    files = args or [os.path.join(ROOT, 'README.md')] + sorted(
        os.path.join(ROOT, 'docs', f) for f in os.listdir(os.path.join(ROOT, 'docs')) if f.endswith('.md'))
    total, broken = 0, []
    for md in files:
        c, b = check(os.path.abspath(md))
        total += c
        broken += b
    for b in broken:
        print(b)
    print('%d relative links in %d files, %d broken' % (total, len(files), len(broken)))
    return 1 if broken else 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
