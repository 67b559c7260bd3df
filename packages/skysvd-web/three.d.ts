// Types of skysvd-web/three (hand-written; they describe src/three.js). three.js is a peer
// dependency; its types come from @types/three when installed.
// Axes: three.js frame X east, Y up, Z south; skysvd's [east, north, up] = (X, -Z, Y).

import type { BufferGeometry, DirectionalLight, Material, Mesh, ShaderMaterial, SphericalHarmonics3, Texture, Vector3, WebGLRenderer } from 'three';
import type { SkyModel, RGB, Vec3 } from './index.js';

export interface SkySVDOptions {
  /** Needed for reconstruction 'gpu'. */
  renderer?: WebGLRenderer | null;
  /** Where the sky map is reconstructed when the viewpoint changes. Default 'cpu'. */
  reconstruction?: 'cpu' | 'gpu';
  /** false: no sun disc. Default true. */
  sunDisc?: boolean;
  /** Linear multiplier of the sky's radiance in its shader. Default 1. */
  exposure?: number;
}

export interface SkySVDView {
  altitude_m: number;
  sun_elevation_deg: number;
  /** Compass bearing of the sun, clockwise from north. */
  sun_azimuth_deg: number;
}

/** skysvd's sky as a three.js Mesh: linear radiance (W m^-2 sr^-1) x exposure, then three's tone mapping. */
export declare class SkySVD extends Mesh<BufferGeometry, ShaderMaterial> {
  constructor(model: SkyModel, options?: SkySVDOptions);
  readonly isSkySVD: true;
  readonly model: SkyModel;
  readonly reconstruction: 'cpu' | 'gpu';
  /** Unit vector toward the sun, three.js frame. */
  readonly sunDirection: Vector3;
  /** The reconstructed sky map (columns x rows). */
  readonly skyMapTexture: Texture;
  exposure: number;
  /** The current viewpoint, null before the first update. */
  readonly view: SkySVDView | null;
  /** Sets (part of) the viewpoint; reconstructs the map when altitude or sun elevation changed. */
  update(view: Partial<SkySVDView>): this;
  /** 1 / L98 at the current viewpoint. */
  autoExposure(): number;
  /** W m^-2 normal to the beam. */
  sunIrradiance(): RGB;
  /** colour x intensity = sun irradiance; position = target + distance x sunDirection. */
  sunLight<T extends DirectionalLight>(light: T, options?: { distance?: number }): T;
  /** skysvd's SH coefficients (world frame x east, y north, z up). */
  sh9(): RGB[];
  /** The sky's SH in three's frame, for a LightProbe of intensity 1. */
  ambientSH(target?: SphericalHarmonics3): SphericalHarmonics3;
  /**
   * A built-in material seen through the model's aerial perspective (L T + L_in after its
   * lighting, the camera at this sky's altitude): installs onBeforeCompile. Needs a model with
   * an aerial perspective. metresPerUnit: the length of one world unit (default 1). cache:
   * {maxDistance_m, size?} reads it from the sky's aerial-perspective cache (filled on the GPU
   * at each viewpoint; two filtered fetches a fragment; surfaces beyond maxDistance_m read its
   * values; one cache per sky, the last settings serving every material); null or absent: the
   * whole lookup per fragment.
   */
  fog<M extends Material>(material: M, options?: { metresPerUnit?: number; cache?: { maxDistance_m: number; size?: [number, number, number] } | null }): M;
  dispose(): void;
}

export declare function shToThree(sh9: RGB[], target?: SphericalHarmonics3): SphericalHarmonics3;
export declare function enuToThree(enu: Vec3 | readonly number[], target?: Vector3): Vector3;
export declare function threeToEnu(v: { x: number; y: number; z: number }): Vec3;
/** three's CustomToneMapping becomes 1 - e^-(exposure x) (global: edits THREE.ShaderChunk); sets toneMapping and sRGB output. */
export declare function installToneCurve<T extends { toneMapping: number; outputColorSpace: string } | null | undefined>(renderer: T): T;
