"""run.py — the desktop GLSL 3.30 entries of shaders/desktop/ on an OpenGL 3.3+ context
(moderngl, headless EGL: Mesa's llvmpipe here, any driver elsewhere) against the conformance
vectors, for each model prepare.mjs wrote (the test model and a version-2 model with column
groups): reconstruct.frag.glsl for every case (u_terms and u_s as the web renderer packs them,
one code path for one factor group or several), the float texture read back and times
row_scale against the `texel` records, probe.frag.glsl at every `radiance` direction.
Tolerance 2e-4 relative + the file's absolute (as the WebGL2 test: GPU exp/pow).

    python tests/desktop_shaders/run.py DIR     (DIR written by prepare.mjs)
"""
import json
import struct
import sys

import moderngl

DIR = sys.argv[1]
ctx = moderngl.create_standalone_context(backend='egl', require=330)
vert = open(f'{DIR}/fullscreen.vert.glsl').read()
probe = ctx.program(vertex_shader=vert, fragment_shader=open(f'{DIR}/probe.frag.glsl').read())
vao_p = ctx.vertex_array(probe, [])
nearest = (moderngl.NEAREST, moderngl.NEAREST)


def check_model(d):
    """(values checked, values out of tolerance, values expected) of one model; prints the worst error."""
    E, Z, nv = d['E'], d['Z'], d['vectors']
    rec_src = open(f'{DIR}/reconstruct.frag.glsl').read()
    rec_src = rec_src.replace('\n', f'\n#define SKYSVD_TERM_VECTORS {nv}\n', 1)
    rec = ctx.program(vertex_shader=vert, fragment_shader=rec_src)
    layers = 4 * nv
    terms = ctx.texture_array((Z, E, layers), 4, open(f"{DIR}/{d['name']}.terms.f32", 'rb').read(), dtype='f4')
    terms.filter = nearest
    cs = [0.0] * (E * Z * 4)
    for i in range(E * Z):
        for c in range(3): cs[i * 4 + c] = d['cs'][i * 3 + c]
    colt = ctx.texture((Z, E), 4, struct.pack(f'{len(cs)}f', *cs), dtype='f4'); colt.filter = nearest
    weights = ctx.texture((nv, E), 4, dtype='f4'); weights.filter = nearest
    skymap = ctx.texture((Z, E), 4, dtype='f4'); skymap.filter = nearest
    fbo = ctx.framebuffer(color_attachments=[skymap])
    vao_r = ctx.vertex_array(rec, [])
    ab = d['tol']['absolute']
    stats = {'n': 0, 'bad': 0, 'worst': 0.0}

    def check(got, want):
        stats['n'] += 1
        err = abs(got - want); stats['worst'] = max(stats['worst'], err / (abs(want) + ab))
        if not err <= 2e-4 * abs(want) + ab: stats['bad'] += 1

    for case in d['cases']:
        weights.write(struct.pack(f'{E * layers}f', *case['s']))
        terms.use(0); colt.use(1); weights.use(2)
        rec['u_terms'] = 0; rec['u_columnScale'] = 1; rec['u_s'] = 2; rec['u_transform'] = d['transform']
        fbo.use(); ctx.viewport = (0, 0, Z, E)
        vao_r.render(moderngl.TRIANGLES, vertices=3)
        px = struct.unpack(f'{Z*E*4}f', fbo.read(components=4, dtype='f4'))
        for r in case['texels']:
            row, col = int(r[0]), int(r[1])
            for c in range(3): check(px[(row * Z + col) * 4 + c] * case['rowScale'], r[2 + c])
        N = len(case['radiance'])
        dirs = []
        for r in case['radiance']: dirs += [r[0], r[1], 0.0, 0.0]
        dt = ctx.texture((N, 1), 4, struct.pack(f'{len(dirs)}f', *dirs), dtype='f4'); dt.filter = nearest
        out = ctx.texture((N, 1), 4, dtype='f4'); ofb = ctx.framebuffer(color_attachments=[out])
        skymap.use(0); dt.use(1)
        probe['u_skyMap'] = 0; probe['u_directions'] = 1; probe['u_rowScale'] = case['rowScale']; probe['u_horizon'] = case['horizon']
        ofb.use(); ctx.viewport = (0, 0, N, 1)
        vao_p.render(moderngl.TRIANGLES, vertices=3)
        q = struct.unpack(f'{N*4}f', ofb.read(components=4, dtype='f4'))
        for j, r in enumerate(case['radiance']):
            for c in range(3): check(q[j * 4 + c], r[2 + c])
    expected = sum(3 * (len(c['texels']) + len(c['radiance'])) for c in d['cases'])
    print(f"# {ctx.info['GL_RENDERER']}, {ctx.info['GL_VERSION']}, model {d['name']} ({d['groups']} factor group(s)): "
          f"{stats['n']} values, worst |diff| / (|expected| + {ab}) = {stats['worst']:.2e}")
    return stats['n'], stats['bad'], expected


passed = failed = 0
for model in json.load(open(f'{DIR}/inputs.json')):
    n, bad, expected = check_model(model)
    passed += n - bad
    failed += bad + (0 if n == expected and n > 0 else 1)
print(f"{passed} passed, {failed} failed")
sys.exit(0 if failed == 0 else 1)
