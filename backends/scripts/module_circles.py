#!/usr/bin/env python3
"""Import circles between the modules (files) of a Rust crate's src/.

Usage: python3 backends/scripts/module_circles.py [SRC_DIR]   (default: backends/src)

An edge A -> B when module A names a path into module B: `use crate::B::..`, `use super::..`,
`pub use child::..`, or an inline `crate::B::x` / `super::x` path. Doc and other comments and
#[cfg(test)] items are ignored. Three views:
  textual:  the module the path names (longest prefix that is a module file);
  resolved: re-exports (`pub use` in the named module) followed to the module defining the item;
  top-level: the resolved edges between the crate's top-level modules (control, lmpc, qp, ...).
Prints every pair A, B with A -> B and B -> A in any view; exit status 1 if there is one.
"""
import os, re, sys

def strip(src):
    out, i, n = [], 0, len(src)
    while i < n:
        c = src[i]
        if src.startswith('//', i):
            j = src.find('\n', i); i = n if j < 0 else j
        elif src.startswith('/*', i):
            depth, i = 1, i + 2
            while i < n and depth:
                if src.startswith('/*', i): depth += 1; i += 2
                elif src.startswith('*/', i): depth -= 1; i += 2
                else: i += 1
        elif c == 'r' and re.match(r'r#*"', src[i:i+10]) and (i == 0 or not (src[i-1].isalnum() or src[i-1] == '_')):
            m = re.match(r'r(#*)"', src[i:]); end = '"' + m.group(1)
            j = src.find(end, i + len(m.group(0))); out.append('""'); i = j + len(end)
        elif c == '"':
            j = i + 1
            while src[j] != '"':
                j += 2 if src[j] == '\\' else 1
            out.append('""'); i = j + 1
        elif c == "'" and re.match(r"'(\\.|[^\\'])'", src[i:i+12]) or (c == "'" and re.match(r"'\\u\{[0-9a-fA-F]+\}'", src[i:i+14])):
            m = re.match(r"'(\\u\{[0-9a-fA-F]+\}|\\.|[^\\'])'", src[i:]); out.append("' '"); i += len(m.group(0))
        else:
            out.append(c); i += 1
    return ''.join(out)

def drop_cfg_test(s):
    while True:
        m = re.search(r'#\[cfg\(test\)\]', s)
        if not m: return s
        i = m.end()
        while True:  # further attributes
            k = re.match(r'\s*#\[[^\]]*\]', s[i:])
            if not k: break
            i += k.end()
        b, sc = s.find('{', i), s.find(';', i)
        if sc != -1 and (b == -1 or sc < b):
            end = sc + 1
        else:
            depth, j = 0, b
            while True:
                if s[j] == '{': depth += 1
                elif s[j] == '}':
                    depth -= 1
                    if depth == 0: break
                j += 1
            end = j + 1
        s = s[:m.start()] + s[end:]

def expand(tree):
    """`a::{b, c::{d, e as f}}` -> [[a,b],[a,c,d],[a,c,e]]"""
    tree = re.sub(r'\s+', '', re.sub(r'\s+as\s+\w+', '', tree))  # `x as y` names x
    def parse(t):
        res, depth, start, parts = [], 0, 0, []
        for k, ch in enumerate(t):
            if ch == '{': depth += 1
            elif ch == '}': depth -= 1
            elif ch == ',' and depth == 0: parts.append(t[start:k]); start = k + 1
        parts.append(t[start:])
        for p in parts:
            if not p: continue
            if '{' in p:
                pre = p[:p.index('{')].rstrip(':')
                inner = p[p.index('{') + 1:p.rindex('}')]
                for sub in parse(inner):
                    res.append(([x for x in pre.split('::') if x]) + sub)
            else:
                res.append(p.split('::'))
        return res
    return parse(tree)

def main(src_dir):
    files = {}
    for root, _, names in os.walk(src_dir):
        for nm in names:
            if not nm.endswith('.rs'): continue
            rel = os.path.relpath(os.path.join(root, nm), src_dir)[:-3].split(os.sep)
            if rel[-1] in ('mod', 'lib', 'main'): rel = rel[:-1]
            files[tuple(rel)] = os.path.join(root, nm)
    mods = set(files)
    text = {m: drop_cfg_test(strip(open(p, encoding='utf-8').read())) for m, p in files.items()}
    use_re = re.compile(r'\b(pub(?:\([^)]*\))?\s+)?use\s+([^;]+);')
    def absolute(mod, segs):
        if not segs: return None
        if segs[0] == 'crate': return list(segs[1:])
        if segs[0] in ('self', 'super'):
            base = list(mod)
            while segs and segs[0] in ('self', 'super'):
                if segs[0] == 'super': base = base[:-1]
                segs = segs[1:]
            return base + list(segs)
        if tuple(mod) + (segs[0],) in mods: return list(mod) + list(segs)  # 2018 relative path to a child
        return None  # external crate or local item
    def target(path):
        k = len(path)
        while k > 0 and tuple(path[:k]) not in mods: k -= 1
        return tuple(path[:k]), path[k:]
    # re-exports: module -> name -> absolute source path
    reexp = {m: {} for m in mods}
    uses = {m: [] for m in mods}  # (absolute path, is_pub_use)
    for m, s in text.items():
        for um in use_re.finditer(s):
            for segs in expand(um.group(2)):
                a = absolute(m, segs)
                if a is None: continue
                uses[m].append(a)
                if um.group(1) and segs[-1] not in ('*', 'self'): reexp[m][segs[-1]] = a
        rest = use_re.sub(' ', s)
        for pm in re.finditer(r'(?<![\w:])((?:crate|super|self)(?:::\w+)+)', rest):
            a = absolute(m, pm.group(1).split('::'))
            if a is not None: uses[m].append(a)
    def resolve(path, seen=0):
        mod, rest = target(path)
        if rest and rest[0] in reexp[mod] and seen < 20:
            return resolve(reexp[mod][rest[0]] + rest[1:], seen + 1)
        return mod
    def name(m): return 'crate::' + '::'.join(m) if m else 'crate'
    bad = 0
    for view in ('textual', 'resolved', 'top-level'):
        edges = {}
        for m, lst in uses.items():
            for a in lst:
                t = target(a)[0] if view == 'textual' else resolve(a)
                src = m
                if view == 'top-level': src, t = m[:1], t[:1]
                if t != src: edges.setdefault(src, set()).add(t)
        pairs = sorted({tuple(sorted((a, b))) for a in edges for b in edges[a] if a in edges.get(b, ())})
        print(f'{view}: {sum(len(v) for v in edges.values())} edges between {len(mods)} modules, {len(pairs)} circle(s)')
        for a, b in pairs:
            kind = 'parent/child' if a == b[:len(a)] or b == a[:len(b)] else 'siblings/cousins'
            print(f'  {name(a)} <-> {name(b)}   ({kind})')
        bad += len(pairs)
    return 1 if bad else 0

if __name__ == '__main__':
    default = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'src')
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else default))
