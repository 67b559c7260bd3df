// camera.glsl — the viewer's camera and display uniforms for its comparison passes (GLSL ES
// 3.00; after skysvd_common.glsl): the same ray and display rule as the package's sky pass.
uniform vec4 u_viewport;      // x0, y0, width, height (window pixels) of the camera image
uniform vec3 u_forward;
uniform vec3 u_right;
uniform vec3 u_up;
uniform vec2 u_tanHalf;       // tan(fov/2), tan(fov/2) height / width (horizontal fov)
uniform vec3 u_sunDirection;
uniform float u_altitude;     // m
uniform float u_exposure;     // x = exposure * radiance

vec3 viewer_ray() {
  vec2 uv = (gl_FragCoord.xy - u_viewport.xy) / u_viewport.zw;
  return skysvd_perspective_ray(uv * 2.0 - 1.0, u_forward, u_right, u_up, u_tanHalf);
}

vec4 viewer_display(vec3 radiance) {
  return vec4(skysvd_display(u_exposure * radiance), 1.0);
}
