// The three.js classes replay.html uses. `npm ci` runs the package's "build" script (via
// "prepare"), where esbuild bundles only these, minified, into one classic script that
// defines a global THREE: replay.html inlines it, so the page needs no module loader and
// no server (ES modules cannot be imported from file:// pages).
export {
  AmbientLight,
  BoxGeometry,
  CapsuleGeometry,
  Color,
  CylinderGeometry,
  DirectionalLight,
  DoubleSide,
  Fog,
  Group,
  HemisphereLight,
  Mesh,
  MeshLambertMaterial,
  PerspectiveCamera,
  PlaneGeometry,
  Quaternion,
  REVISION,
  Scene,
  SphereGeometry,
  SRGBColorSpace,
  Vector3,
  WebGLRenderer,
} from "three";
