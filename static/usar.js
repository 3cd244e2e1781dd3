// The USAR mission for any page: `index.html`, the embedding examples in
// static/embed/, or a researcher's own page (docs/embedding.md).
//
//   import { load, Mission } from './static/usar.js';
//   await load();
//   const mission = await Mission.create(element, { mission: 'saturn-a', role: 'medic' });
//   mission.on('end', (e) => console.log(e.summary));
//   mission.start();
//
// `load()` initialises the wasm package once and installs the loaders the
// mission asks for after its first frame: the score forecaster, the
// advisor's learned gate and the learned teammates' policy (tract in a second
// wasm module, static/forecast, with the models of static/models), and the
// model cards a page reads before its first frame (a learned team's mission). Every URL is relative to this file, so
// the page that imports it may live anywhere on the same server.
import init, { Mission, apiVersion, resolveConfig } from './pkg/usar_web.js';

export { Mission, apiVersion, resolveConfig };

const here = new URL('.', import.meta.url);
// One runtime for both models: it is initialised once, even when both ask at once.
let runtimeReady;
const loadRuntime = () => runtimeReady ??= import(new URL('forecast/usar_forecast.js', here).href)
  .then(async (runtime) => { await runtime.default(); return runtime; });
// static/models/index.json lists the shipped models, so a model that is not
// shipped is refused in words, without a failed request.
let shipped;
const shippedModels = () => shipped ??= fetch(new URL('models/index.json', here))
  .then((r) => { if (!r.ok) throw new Error('static/models/index.json: HTTP ' + r.status); return r.json(); })
  .then((j) => j.models);
// `kind`: the runtime's class for the model, checked before any fetch.
const loadModel = async (name, kind) => {
  const runtime = await loadRuntime();
  if (typeof runtime[kind] !== 'function') throw new Error('the forecast module has no ' + kind);
  if (!(await shippedModels()).includes(name)) throw new Error('no ' + name + ' model is shipped');
  const get = async (file) => {
    const r = await fetch(new URL('models/' + file, here));
    if (!r.ok) throw new Error(file + ': HTTP ' + r.status);
    return r;
  };
  const [onnx, card] = await Promise.all([
    get(name + '.onnx').then((r) => r.arrayBuffer()),
    get(name + '.json').then((r) => r.text()),
  ]);
  return new runtime[kind](new Uint8Array(onnx), card);
};

// A shipped model's card (its JSON text), without the runtime.
const loadCard = async (name) => {
  if (!(await shippedModels()).includes(name)) throw new Error('no ' + name + ' model is shipped');
  const r = await fetch(new URL('models/' + name + '.json', here));
  if (!r.ok) throw new Error(name + '.json: HTTP ' + r.status);
  return r.text();
};

let ready;
/** Initialises the wasm package and the model loaders (once; later calls share the first). */
export function load() {
  return ready ??= init().then(() => {
    globalThis.usarLoadForecaster = (name) => loadModel(name, 'WasmForecaster');
    globalThis.usarLoadGate = (name) => loadModel(name, 'WasmGate');
    globalThis.usarLoadPolicy = (name) => loadModel(name, 'WasmPolicy');
    globalThis.usarLoadCard = loadCard;
  });
}
