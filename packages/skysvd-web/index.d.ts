// Types of skysvd-web (hand-written; they describe src/*.js).
// Angles are degrees where a name ends in _deg, radians in _rad; radiance is linear sRGB,
// W m^-2 sr^-1; world frame x east, y north, z up; azimuths are compass bearings; a view
// azimuth given to a model is relative to the sun's bearing.

export type RGB = [number, number, number];
export type Vec3 = [number, number, number];

export declare const MAGIC: 'SKYSVDMD';
/** The newest format version the reader reads (it reads every version from 1). */
export declare const FORMAT_VERSION: 4;
export declare const SRGB_LUMINANCE_WEIGHTS: readonly [number, number, number];
export declare const EXPOSURE_PERCENTILE: 0.98;
export declare const LUMINOUS_EFFICACY_LM_PER_W: 683;

/** A model file that cannot be read; the message names what is wrong. */
export declare class ModelError extends Error {
  name: 'ModelError';
}

/** A WebGL problem the renderer cannot work around. */
export declare class RendererError extends Error {
  name: 'RendererError';
}

/** A factor group: a contiguous band of elevation rows with its own SVD terms (format version 2). */
export interface FactorGroupInfo {
  readonly first_row: number;
  readonly rows: number;
  readonly terms: number;
}

export interface ModelInfo {
  readonly bytes: number;
  /** The file's format version: 1 (one group of every row), 2 (column groups), 3 (a model family) or 4 (deflated blocks; groups, a family or not). */
  readonly version: 1 | 2 | 3 | 4;
  /** Terms of every group together. */
  readonly terms: number;
  /** The factor groups, in row order, covering every elevation row (one for a version-1 file). */
  readonly groups: readonly FactorGroupInfo[];
  readonly precision: 'q8' | 'f16' | 'f32';
  readonly transform: 'linear' | 'log' | 'gamma';
  readonly atmosphere: { readonly name: string; readonly hash: string };
  readonly altitude: { readonly count: number; readonly min_m: number; readonly max_m: number };
  readonly sun_elevation: { readonly count: number; readonly min_deg: number; readonly max_deg: number };
  readonly sky_map: { readonly rows: number; readonly cols: number };
  readonly bottom_radius_m: number;
  readonly top_radius_m: number;
  readonly sun: { readonly angular_radius_rad: number; readonly limb_darkening_u: number; readonly toa_irradiance_rgb: readonly [number, number, number] };
  /** The aerial perspective's grid and terms, or null when the file has none. */
  readonly aerial: AerialInfo | null;
  /** The conditions shown (a family's selected ones); null where the atmosphere does not define one. */
  readonly conditions: Conditions;
  /** A model family's condition axes and their baked values; [] for one atmosphere. */
  readonly condition_axes: ReadonlyArray<{ readonly name: keyof Conditions; readonly values: readonly number[] }>;
  /** The file's JSON header as read. */
  readonly header: Record<string, unknown>;
}

/** One reconstructed sky map at a viewpoint. */
export declare class SkyMap {
  /** Elevation rows and relative-azimuth columns. */
  readonly rows: number;
  readonly cols: number;
  /** Radiance [row][col][rgb]. */
  readonly values: Float32Array;
  /** The viewpoint, clamped to the model's axes. */
  readonly altitude_m: number;
  readonly sun_elevation_deg: number;
  /** Elevation of the geometric horizon (rows rows/2.. lie above it). */
  readonly horizon_deg: number;
  /** From above the atmosphere, the elevation (rad) above which the view is space (radiance 0); Infinity inside it. */
  readonly space_rad: number;
  radiance(view_azimuth_deg: number, view_elevation_deg: number): RGB;
  /** Bilinear lookup at fractional (column, row) coordinates. */
  lookup(column: number, row: number): RGB;
  l98(): number;
  irradiance(normal: Vec3, sun_azimuth_deg: number): RGB;
  sh9(sun_azimuth_deg: number): RGB[];
}

export interface AerialInfo {
  readonly azimuth_count: number;
  readonly elevation_count: number;
  /** Nodes along each view ray, d_j = D (j / (n - 1))^2 (D the ray's length), eye and end included. */
  readonly distance_count: number;
  /** The transmittance grid: altitudes x rows x distance nodes. */
  readonly transmittance_altitude_count: number;
  readonly transmittance_row_count: number;
  readonly transmittance_distance_count: number;
  readonly terms: number;
  /** g of the fraction f = column_scale g(sum): 'gamma' (max(sum, 0)^2.4) or 'linear' (files written before it). */
  readonly transform: 'gamma' | 'linear';
}

/** In-scatter (W m^-2 sr^-1) and transmittance of a view segment: L_seen = L_surface * transmittance + inscatter. */
export interface AerialPerspective {
  inscatter: RGB;
  transmittance: RGB;
}

/** One frame's transmittance (aerial.js TransmittanceVolume); angles in radians. */
export interface TransmittanceVolume {
  /** [row][node 0..n-1][X, Y, Z]: optical depths, non-decreasing along the nodes, node 0 = 0. */
  readonly depth: Float32Array;
  /** [row][node][X, Y, Z]: the monotone cubic's slopes dτ/dx (x the fraction of the row's ray). */
  readonly slope: Float32Array;
  /** Each row's view-ray length, m. */
  readonly rowLength_m: Float64Array;
  /** A of T_rgb = clamp(A T_xyz, 0, 1), rows. */
  readonly xyzToRgb: number[][];
  /** τ per XYZ channel of the first distance_m of the ray. */
  depthXyz(elevation_rad: number, distance_m: number): [number, number, number];
  /** T per linear-sRGB channel, clamp(A exp(-τ_xyz), 0, 1). */
  transmittance(elevation_rad: number, distance_m: number): RGB;
}

/** One frame's aerial perspective at a viewpoint (SkyModel.aerialVolume); angles in radians. */
export interface AerialVolume {
  /** The viewpoint, clamped to the model's axes. */
  readonly altitude_m: number;
  readonly sun_rad: number;
  /** [elevation][azimuth][node 0..n-1][X, Y, Z] in [0, 1]: the fraction of the sky's radiance scattered in, per CIE XYZ channel. */
  readonly fraction: Float32Array;
  /** The same layout: df/dx at each node (x the fraction of the row's ray), the monotone cubic's slopes between which a distance is read. */
  readonly slope: Float32Array;
  /** The transmittance at the viewpoint altitude, on its own grid (rows on the ray-length mapping, XYZ optical depths). */
  readonly transmittance: TransmittanceVolume;
  /** Each elevation row's view-ray length, m. */
  readonly rowLength_m: Float64Array;
  /** [fraction (XYZ), transmittance (rgb)] of the first distance_m of the ray (relative azimuth, elevation in rad). */
  segment(azimuth_rad: number, elevation_rad: number, distance_m: number): [RGB, RGB];
  /** With `map` the sky map of the same viewpoint: L_in = M (fraction ⊙ M⁻¹ L_sky), M the XYZ → linear-sRGB matrix (the sky itself for the whole ray). */
  aerialPerspective(map: SkyMap, azimuth_rad: number, elevation_rad: number, distance_m: number): AerialPerspective;
}

/** Sun and sky light at a surface point's own altitude (SkyModel.surfaceLight). */
export interface SurfaceLight {
  readonly sun_transmittance: RGB;
  /** W m^-2 on a surface facing the sun (times max(0, n.s)). */
  readonly sun_irradiance: RGB;
  /** The sky's order-2 SH with the sun at bearing 0, 9 x [r, g, b]. */
  readonly sky_sh9_sun_frame: RGB[];
  /** Sky irradiance, W m^-2, on a surface of world normal `normal` for a sun at that bearing (rad). */
  skyIrradiance(normal: Vec3, sun_azimuth_rad: number): RGB;
  /** The sky's SH in the world frame for a sun at that bearing (rad). */
  skySh9(sun_azimuth_rad: number): RGB[];
}

export interface Coefficients {
  /** s_k at the viewpoint: each group's s_g,k one after the other, in info.groups' order. */
  s: Float32Array;
  rowScale: number;
  altitude_m: number;
  sun_rad: number;
}

/** Atmospheric conditions (docs/atmosphere.md "Conditions"). */
export interface Conditions {
  /** Meteorological visibility at the ground, km. */
  readonly visibility_km: number | null;
  /** Total ozone column, Dobson units. */
  readonly ozone_du: number | null;
  readonly ground_albedo: number | null;
}

/** A loaded `.skysvd` model. */
export declare class SkyModel {
  readonly info: ModelInfo;
  /** The model at other conditions (a new model; null, NaN or absent keeps a value): a family interpolates between its baked conditions, clamped to its axes; throws ModelError for a condition the model does not vary. */
  withConditions(request: Partial<{ visibility_km: number | null; ozone_du: number | null; ground_albedo: number | null }>): SkyModel;
  /** Radiance for one direction: view azimuth relative to the sun, view elevation. */
  radiance(altitude_m: number, sun_elevation_deg: number, view_azimuth_deg: number, view_elevation_deg: number): RGB;
  /** The sky map at a viewpoint: values [row][col][rgb] (Float32Array) plus rows/cols. */
  skyMap(altitude_m: number, sun_elevation_deg: number): SkyMap;
  /** Interpolated s_k and row scale (what a GPU reconstruction needs per frame). */
  coefficients(altitude_m: number, sun_elevation_deg: number): Coefficients;
  /** Radiance at the centre of the sun's disc. */
  sunRadiance(altitude_m: number, sun_elevation_deg: number): RGB;
  /** Solar irradiance on a surface facing the sun, W m^-2. */
  sunIrradiance(altitude_m: number, sun_elevation_deg: number): RGB;
  sunTransmittance(altitude_m: number, sun_elevation_deg: number): RGB;
  /** The auto-exposure key: solid-angle-weighted 98th percentile of luminance weight Y above the horizon. */
  l98(altitude_m: number, sun_elevation_deg: number): number;
  /** Sky irradiance (sun disc excluded), W m^-2, on a surface of world normal [east, north, up]. */
  irradiance(altitude_m: number, sun_elevation_deg: number, sun_azimuth_deg: number, normal: Vec3): RGB;
  /** Order-2 SH coefficients of the sky, world frame: 9 x [r, g, b]. */
  sh9(altitude_m: number, sun_elevation_deg: number, sun_azimuth_deg: number): RGB[];
  /** One frame's aerial perspective at a viewpoint; null when the model has none. */
  aerialVolume(altitude_m: number, sun_elevation_deg: number): AerialVolume | null;
  /** In-scatter and transmittance of the first distance_m of one view ray (degrees); throws ModelError without an aerial perspective. */
  aerialPerspective(altitude_m: number, sun_elevation_deg: number, view_azimuth_deg: number, view_elevation_deg: number, distance_m: number): AerialPerspective;
  /** Sun and sky light at a surface point of that altitude (sun elevation above its horizon); throws ModelError without an aerial perspective. */
  surfaceLight(altitude_m: number, sun_elevation_deg: number): SurfaceLight;
  /** round(255 sRGB(1 - e^-x)) of an exposed value x. */
  displayCode(x: number): number;
  /** 683 / (1.2 2^EV100). */
  exposureFromEv100(ev100: number): number;
}

export declare function loadModel(buffer: ArrayBuffer | ArrayBufferView): SkyModel;
export declare function crc32(bytes: Uint8Array, start?: number, end?: number): number;
export declare function displayCode(x: number): number;
export declare function exposureFromEv100(ev100: number): number;
export declare function srgbEncode(linear: number): number;
export declare function toneMap(x: number): number;
export declare function luminanceWeight(rgb: ArrayLike<number>, offset?: number): number;
export declare function sh9Basis(direction: Vec3): number[];
export declare function sh9Irradiance(coefficients: RGB[], normal: Vec3): RGB;
/** SH coefficients turned about the vertical by a bearing (rad, clockwise from north). */
export declare function rotateSh9AboutUp(sh9: RGB[], bearing_rad: number): RGB[];
/** [length m, meets the ground] of a view ray from radius r with direction cosine mu to the zenith. */
export declare function viewRayLength_m(bottom_radius_m: number, top_radius_m: number, r_m: number, mu: number): [number, boolean];
/** The aerial perspective's one distance mapping. */
export declare const DISTANCE_MAPPING: 'quadratic';
/** Largest optical depth a model may hold. */
export declare const MAX_OPTICAL_DEPTH: 50;
export declare function skyPercentile(axes: unknown, altitude_m: number, values: ArrayLike<number>, fraction?: number): number;

export type Exposure = 'auto' | number | { ev100: number } | { scale: number };

export interface Frame {
  altitude_m: number;
  sun_elevation_deg: number;
  sun_azimuth_deg?: number;
  yaw_deg?: number;
  pitch_deg?: number;
  /** Horizontal field of view (perspective). Default 70. */
  fov_deg?: number;
  projection?: 'perspective' | 'equirect';
  /** Default 'auto' (1 / L98). */
  exposure?: Exposure;
  /** false: no sun disc. */
  sun?: boolean;
  /** [x, y, width, height] in pixels of the target; default the drawing buffer. */
  viewport?: [number, number, number, number];
  /** Default null (the canvas). */
  framebuffer?: WebGLFramebuffer | null;
  /** How to draw this frame; default the renderer's `path`. */
  path?: RenderPath;
}

/**
 * 'exact': the conformance-tested lookup, sun disc and tone curve per pixel. 'display-map':
 * the displayed sky resampled into a small map when the viewpoint or exposure changes, one
 * filtered fetch per pixel, the exact pass around the sun (perspective frames; equirectangular
 * ones are drawn exactly).
 */
export type RenderPath = 'exact' | 'display-map';

export interface SkyRendererOptions {
  /** Default 'exact'. */
  path?: RenderPath;
  /** [columns, rows] of the display map (rows even); default 2 (Z - 1) + 1 x max(256, 4 E). */
  displayMapSize?: [number, number];
}

export interface ViewState {
  altitude_m: number;
  sun_elevation_deg: number;
  rowScale: number;
  horizon_rad: number;
  /** u_space: from above the atmosphere, the elevation (rad, < 0) above which the view is space; 0 inside it. */
  space_rad: number;
  /** The viewpoint's aerial volume and ray geometry (u_aerialGeometry) once aerialUniforms() made them, else null. */
  aerial: { volume: AerialVolume; geometry: [number, number, number]; rows: [number, number, number, number]; xyzToRgb: number[]; fractionNodes: number } | null;
  l98(): number;
}

export interface SamplerValue {
  texture: WebGLTexture;
  target: number;
  unit: number;
}

/** Distance layers of the aerial-perspective cache by default (SkyRenderer.aerialCacheUniforms). */
export declare const AERIAL_CACHE_LAYERS: number;

export declare class SkyRenderer {
  constructor(gl: WebGL2RenderingContext, options?: SkyRendererOptions);
  readonly gl: WebGL2RenderingContext;
  /** How render() draws (a frame's `path` overrides it). */
  path: RenderPath;
  /** The 'display-map' path's map (sRGB, RGBA8) once drawn, else null. */
  readonly displayMapTexture: WebGLTexture | null;
  /** Format of the reconstructed sky map. */
  readonly targetFormat: 'RGBA32F' | 'RGBA16F';
  /** The reconstructed map (columns x rows, radiance / rowScale) after update()/render(). */
  readonly skyMapTexture: WebGLTexture | null;
  setModel(model: SkyModel): void;
  disposeModel(): void;
  dispose(): void;
  /** Reconstructs the sky map at a viewpoint (when it changed). */
  update(altitude_m: number, sun_elevation_deg: number): ViewState;
  exposureScale(exposure: Exposure | undefined, view: ViewState): number;
  /** The sky pass's uniforms for a frame (samplers as {texture, target, unit}). */
  frameUniforms(frame: Frame): Record<string, number | number[] | SamplerValue>;
  render(frame: Frame): ViewState & { exposure: number };
  /** GPU lookup at [relative azimuth, elevation] pairs (rad): [r, g, b] per pair. */
  probe(altitude_m: number, sun_elevation_deg: number, directions_rad: ArrayLike<number>): Float32Array;
  /**
   * The uniforms of shaders/skysvd_aerial.glsl at the current viewpoint (after update() or
   * render(); samplers on units 2 and 3), or null when the model has no aerial perspective.
   * Use with frameUniforms()' u_skyMap, u_rowScale, u_horizon and u_space.
   */
  aerialUniforms(): Record<string, number | number[] | SamplerValue> | null;
  /**
   * The uniforms of shaders/skysvd_aerial_cache.glsl at the current viewpoint (samplers on
   * units 4 and 5): the aerial perspective in front of a surface cached in two 3-D textures of
   * `size` [relative azimuths, elevations, distance layers] (default the model's aerial grid's
   * directions and AERIAL_CACHE_LAYERS) out to maxDistance_m, filled on the GPU once per
   * viewpoint; a surface then costs two filtered fetches. Use with frameUniforms()' u_horizon.
   * null when the model has no aerial perspective.
   */
  aerialCacheUniforms(maxDistance_m: number, size?: [number, number, number] | null): Record<string, number | number[] | SamplerValue> | null;
  /**
   * GPU aerial perspective at [relative azimuth rad, elevation rad, distance m] triples: [r, g, b]
   * per triple; with opts.cache, read from the viewpoint's cache (in front of a surface).
   */
  probeAerial(altitude_m: number, sun_elevation_deg: number, segments: ArrayLike<number>, opts?: { cache?: { maxDistance_m: number; size?: [number, number, number] } }): { inscatter: Float32Array; transmittance: Float32Array };
  readSkyMap(altitude_m: number, sun_elevation_deg: number): { rows: number; cols: number; rowScale: number; texels: Float32Array };
  /** The rectangle (normalised device coordinates: centre x, y, half width, half height) the 'display-map' path redraws exactly around the sun, or null. */
  sunQuad(uniforms: Record<string, number | number[] | SamplerValue>): [number, number, number, number] | null;
}

/** The GLSL of shaders/ (GLSL ES 3.00 entries with includes resolved, and the libraries). */
export declare const shaders: {
  readonly FULLSCREEN_VERT: string;
  readonly RECONSTRUCT_FRAG: string;
  readonly SKY_FRAG: string;
  readonly PROBE_FRAG: string;
  readonly DISPLAY_MAP_FRAG: string;
  readonly SKY_FAST_FRAG: string;
  readonly SUN_QUAD_VERT: string;
  readonly SKYSVD_COMMON: string;
  readonly SKYSVD_RECONSTRUCT: string;
  readonly SKYSVD_LOOKUP: string;
  readonly SKYSVD_SKY: string;
  readonly SKYSVD_DISPLAY_MAP: string;
  readonly SKYSVD_AERIAL: string;
  readonly SKYSVD_AERIAL_CACHE: string;
  readonly AERIAL_PROBE_FRAG: string;
  readonly AERIAL_CACHE_FRAG: string;
};
