// skysvd_sky.glsl — the sky seen through a camera (GLSL ES 3.00 and 3.30; needs
// skysvd_common.glsl and skysvd_lookup.glsl before it): sky-map lookup, sun disc above the
// horizon, exposure, tone curve and sRGB (the runtime's render_display_into per pixel).

uniform vec4 u_viewport;       // x0, y0, width, height of the image in window pixels
uniform int u_projection;      // 0 perspective, 1 equirectangular
uniform vec3 u_forward;        // camera basis (world frame): view centre at (yaw, pitch)
uniform vec3 u_right;          // bearing yaw + 90 deg, on the horizon
uniform vec3 u_up;
uniform vec2 u_tanHalf;        // tan(fov/2), tan(fov/2) height / width (horizontal fov)
uniform float u_yaw;           // rad, for the equirectangular projection
uniform vec2 u_sunBearing;     // (sin, cos) of the sun's bearing
uniform vec3 u_sunDirection;   // unit vector toward the sun
uniform vec3 u_sunRadiance;    // disc-centre radiance, W m^-2 sr^-1 (zeros: no disc)
uniform float u_sunAngularRadius;
uniform float u_sunLimbU;
uniform float u_exposure;      // linear multiplier: x = exposure * radiance

// Linear radiance of the sky and sun disc along world direction d (unit).
vec3 skysvd_sky_and_sun(vec3 d) {
  vec2 angles = skysvd_relative_angles(d, u_sunBearing);
  vec3 radiance = skysvd_sky_radiance(angles.x, angles.y);
  if (angles.y > u_horizon) radiance += u_sunRadiance * skysvd_sun_limb(d, u_sunDirection, u_sunAngularRadius, u_sunLimbU);
  return radiance;
}

// World direction of the window pixel at frag (gl_FragCoord.xy).
vec3 skysvd_camera_ray(vec2 frag) {
  vec2 uv = (frag - u_viewport.xy) / u_viewport.zw;
  if (u_projection == 1) return skysvd_equirect_ray(uv, u_yaw);
  return skysvd_perspective_ray(uv * 2.0 - 1.0, u_forward, u_right, u_up, u_tanHalf);
}
