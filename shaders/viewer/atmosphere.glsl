// atmosphere.glsl — Earth constants (km) and geometry of the comparison ray marcher after
// Hillaire (2020), "A Scalable and Production Ready Sky and Atmosphere Rendering Technique".
const float RB = 6360.0;
const float RT = 6420.0;
const vec3 RAY_S = vec3(5.802, 13.558, 33.1) * 1e-3;   // km^-1
const float MIE_S = 3.996e-3;
const float MIE_E = 4.44e-3;
const vec3 OZONE_A = vec3(0.650, 1.881, 0.085) * 1e-3;
const float ALBEDO = 0.1;
const vec2 TLUT = vec2(256.0, 64.0);
const vec2 MSLUT = vec2(32.0, 32.0);

struct Medium { vec3 rayS; float mieS; vec3 scat; vec3 ext; };

Medium medium(float r) {
  float h = max(r - RB, 0.0);
  float dR = exp(-h / 8.0);
  float dM = exp(-h / 1.2);
  float dO = max(0.0, 1.0 - abs(h - 25.0) / 15.0);
  Medium m;
  m.rayS = RAY_S * dR;
  m.mieS = MIE_S * dM;
  m.scat = m.rayS + vec3(m.mieS);
  m.ext = m.rayS + vec3(MIE_E * dM) + OZONE_A * dO;
  return m;
}

// Distance along (r, mu) to where the ray leaves the top of the atmosphere (0 if it misses it).
float distanceToTop(float r, float mu) {
  float disc = r * r * (mu * mu - 1.0) + RT * RT;
  return disc < 0.0 ? 0.0 : max(0.0, -r * mu + sqrt(disc));
}
// Distance along (r, mu) to where the ray enters the atmosphere: 0 inside it, tmax (no air)
// when a viewpoint above the top looks past it.
float distanceIntoTop(float r, float mu, float tmax) {
  if (r <= RT) return 0.0;
  float disc = r * r * (mu * mu - 1.0) + RT * RT;
  return mu < 0.0 && disc >= 0.0 ? min(-r * mu - sqrt(disc), tmax) : tmax;
}
// Distance to the ground, or -1 when the ray misses it. hr = r - RB (precise).
float distanceToGround(float r, float hr, float mu) {
  if (mu >= 0.0) return -1.0;
  float disc = r * r * mu * mu - hr * (2.0 * RB + hr);
  if (disc < 0.0) return -1.0;
  return max(0.0, -r * mu - sqrt(disc));
}
