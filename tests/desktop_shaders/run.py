"""run.py — the desktop GLSL 3.30 entries of shaders/desktop/ on an OpenGL 3.3+ context
(moderngl, headless EGL: Mesa's llvmpipe here, any driver elsewhere) against the conformance
vectors: reconstruct.frag.glsl for every case, the float texture read back and times
row_scale against the `texel` records, probe.frag.glsl at every `radiance` direction.
Tolerance 2e-4 relative + the file's absolute (as the WebGL2 test: GPU exp/pow).

    python tests/desktop_shaders/run.py DIR     (DIR written by prepare.mjs)
"""
import json
import struct
import sys

import moderngl

DIR = sys.argv[1]
d = json.load(open(f'{DIR}/inputs.json'))
E, Z, L = d['E'], d['Z'], d['L']
ctx = moderngl.create_standalone_context(backend='egl', require=330)
nv = (L + 3) // 4
vert = open(f'{DIR}/fullscreen.vert.glsl').read()
rec_src = open(f'{DIR}/reconstruct.frag.glsl').read()
rec_src = rec_src.replace('\n', f'\n#define SKYSVD_TERM_VECTORS {nv}\n', 1)
rec = ctx.program(vertex_shader=vert, fragment_shader=rec_src)
probe = ctx.program(vertex_shader=vert, fragment_shader=open(f'{DIR}/probe.frag.glsl').read())
layers = 4 * nv
tdata = [0.0] * (layers * E * Z * 4)
for k in range(L):
    for i in range(E * Z):
        for c in range(3):
            tdata[(k * E * Z + i) * 4 + c] = d['t'][(k * E * Z + i) * 3 + c]
terms = ctx.texture_array((Z, E, layers), 4, struct.pack(f'{len(tdata)}f', *tdata), dtype='f4')
terms.filter = (moderngl.NEAREST, moderngl.NEAREST)
cs = [0.0] * (E * Z * 4)
for i in range(E * Z):
    for c in range(3): cs[i * 4 + c] = d['cs'][i * 3 + c]
colt = ctx.texture((Z, E), 4, struct.pack(f'{len(cs)}f', *cs), dtype='f4'); colt.filter = (moderngl.NEAREST, moderngl.NEAREST)
skymap = ctx.texture((Z, E), 4, dtype='f4'); skymap.filter = (moderngl.NEAREST, moderngl.NEAREST)
fbo = ctx.framebuffer(color_attachments=[skymap])
vao_r = ctx.vertex_array(rec, [])
vao_p = ctx.vertex_array(probe, [])
worst = 0.0; bad = 0; n = 0
ab = d['tol']['absolute']
for case in d['cases']:
    s = case['s'] + [0.0] * (layers - L)
    terms.use(0); colt.use(1)
    rec['u_terms'] = 0; rec['u_columnScale'] = 1; rec['u_transform'] = d['transform']
    rec['u_s'].write(struct.pack(f'{layers}f', *s))
    fbo.use(); ctx.viewport = (0, 0, Z, E)
    vao_r.render(moderngl.TRIANGLES, vertices=3)
    px = struct.unpack(f'{Z*E*4}f', fbo.read(components=4, dtype='f4'))
    def check(got, want):
        global worst, bad, n
        n += 1
        err = abs(got - want); worst = max(worst, err / (abs(want) + ab))
        if not err <= 2e-4 * abs(want) + ab: bad += 1
    for r in case['texels']:
        row, col = int(r[0]), int(r[1])
        for c in range(3): check(px[(row * Z + col) * 4 + c] * case['rowScale'], r[2 + c])
    N = len(case['radiance'])
    dirs = []
    for r in case['radiance']: dirs += [r[0], r[1], 0.0, 0.0]
    dt = ctx.texture((N, 1), 4, struct.pack(f'{len(dirs)}f', *dirs), dtype='f4'); dt.filter = (moderngl.NEAREST, moderngl.NEAREST)
    out = ctx.texture((N, 1), 4, dtype='f4'); ofb = ctx.framebuffer(color_attachments=[out])
    skymap.use(0); dt.use(1)
    probe['u_skyMap'] = 0; probe['u_directions'] = 1; probe['u_rowScale'] = case['rowScale']; probe['u_horizon'] = case['horizon']
    ofb.use(); ctx.viewport = (0, 0, N, 1)
    vao_p.render(moderngl.TRIANGLES, vertices=3)
    q = struct.unpack(f'{N*4}f', ofb.read(components=4, dtype='f4'))
    for j, r in enumerate(case['radiance']):
        for c in range(3): check(q[j * 4 + c], r[2 + c])
print(f"# {ctx.info['GL_RENDERER']}, {ctx.info['GL_VERSION']}: {n} values, worst |diff| / (|expected| + {ab}) = {worst:.2e}")
expected = sum(3 * (len(c['texels']) + len(c['radiance'])) for c in d['cases'])
ok = n == expected and n > 0 and bad == 0
print(f"{n - bad} passed, {bad + (0 if n == expected else 1)} failed")
sys.exit(0 if ok else 1)
