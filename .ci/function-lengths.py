#!/usr/bin/env python3
"""Lists functions longer than a limit (default 120 lines) in the given C++ files; exits 1 if any.

A function is a definition whose header ends in '{' at the start of a line (any indentation),
up to its matching '}'; string and character literals and comments are skipped when counting
braces. Lambdas inside a function count towards the function.
"""
import re
import sys

HEAD = re.compile(r'^(\s*)(?!if\b|for\b|while\b|switch\b|else\b|do\b|namespace\b|struct\b|class\b|enum\b|union\b|extern\b|return\b|case\b)[^;{}]*\)\s*(const\s*)?(noexcept\s*)?(override\s*)?(->\s*[\w:<>, ]+\s*)?(:[^;{]*)?\{\s*$')


def strip(line, state):
    out, i, n = [], 0, len(line)
    while i < n:
        if state['comment']:
            j = line.find('*/', i)
            if j < 0:
                return ''.join(out)
            state['comment'] = False
            i = j + 2
            continue
        c = line[i]
        if line.startswith('//', i):
            break
        if line.startswith('/*', i):
            state['comment'] = True
            i += 2
            continue
        if line.startswith('R"(', i):
            j = line.find(')"', i + 3)
            i = n if j < 0 else j + 2
            continue
        if c in '"\'':
            j = i + 1
            while j < n and line[j] != c:
                j += 2 if line[j] == '\\' else 1
            i = j + 1
            continue
        out.append(c)
        i += 1
    return ''.join(out)


def main():
    args = sys.argv[1:]
    limit = 120
    if args and args[0].startswith('--limit='):
        limit = int(args[0].split('=')[1])
        args = args[1:]
    bad = []
    for path in args:
        lines = open(path, encoding='utf-8').read().split('\n')
        state = {'comment': False}
        code = [strip(l, state) for l in lines]
        i = 0
        while i < len(code):
            # A header may span lines: join up to 4 lines back to the previous ';', '}' or '{'.
            if code[i].rstrip().endswith('{'):
                start = i
                text = code[i]
                while start > 0 and not re.search(r'[;{}]\s*$', code[start - 1]) and \
                        code[start - 1].strip() and i - start < 4 and \
                        not code[start - 1].lstrip().startswith('#'):
                    start -= 1
                    text = code[start] + ' ' + text
                if HEAD.match(text.replace('\n', ' ')) and '=' not in text.split('(')[0]:
                    depth, j = 0, i
                    while j < len(code):
                        depth += code[j].count('{') - code[j].count('}')
                        if depth <= 0:
                            break
                        j += 1
                    length = j - start + 1
                    if length > limit:
                        bad.append((length, path, start + 1, lines[start].strip()[:70]))
                    i = j + 1 if length > 3 and depth <= 0 and not text.strip().startswith(
                        ('struct', 'class')) else i + 1
                    continue
            i += 1
    for length, path, line, head in sorted(bad, reverse=True):
        print(f'{path}:{line}: {length} lines: {head}')
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
