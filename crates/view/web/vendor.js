// What the page takes from three.js (npm, pinned in package-lock.json). build.sh bundles this
// file into ../assets/vendor.js, tree-shaken and minified; the page imports only that file.
export {
  AnimationMixer,
  Box3,
  CylinderGeometry,
  Color,
  DirectionalLight,
  Group,
  HemisphereLight,
  Mesh,
  MeshStandardMaterial,
  PerspectiveCamera,
  PlaneGeometry,
  Quaternion,
  Scene,
  SphereGeometry,
  Vector3,
  WebGLRenderer,
  GridHelper,
  PCFSoftShadowMap,
  MathUtils,
} from 'three';
export { BVHLoader } from 'three/examples/jsm/loaders/BVHLoader.js';
export { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
