// A jsPsych (8.x) plugin that runs one USAR mission as one trial of a
// timeline (docs/embedding.md, "jsPsych").
//
//   import UsarMissionPlugin from './jspsych-usar.js';
//   timeline.push({ type: UsarMissionPlugin, config: { mission: 'saturn-a', role: 'medic' } });
//
// The trial ends when the mission does; its data holds `summary` (the
// mission's end summary), `log` (the session log, JSON Lines, which `usar
// replay` reproduces), `config` (the config the mission ran with, seed
// included) and `api_version`. A mission that cannot start ends the trial
// with `error` (the API's message, naming the config field) instead.
// Needs jsPsych's browser build loaded first (the `jsPsychModule` global).
import { load, Mission, apiVersion } from '../usar.js';

const { ParameterType } = globalThis.jsPsychModule;

const info = {
  name: 'usar-mission',
  version: '1.0.0',
  parameters: {
    /** The mission's config (MissionConfig, static/pkg/usar_web.d.ts). */
    config: { type: ParameterType.OBJECT, default: {} },
    /** How long the end screen stays before the next trial (ms). */
    end_screen_ms: { type: ParameterType.INT, default: 3000 },
  },
  data: {
    summary: { type: ParameterType.OBJECT },
    log: { type: ParameterType.STRING },
    config: { type: ParameterType.OBJECT },
    api_version: { type: ParameterType.STRING },
    error: { type: ParameterType.STRING },
  },
};

class UsarMissionPlugin {
  static info = info;

  constructor(jsPsych) {
    this.jsPsych = jsPsych;
  }

  trial(display_element, trial) {
    const box = document.createElement('div');
    box.className = 'usar-mission';
    display_element.appendChild(box);
    const run = async () => {
      await load();
      const mission = await Mission.create(box, trial.config);
      mission.on('end', ({ summary }) => {
        const data = {
          summary,
          log: mission.log() ?? null,
          config: mission.config,
          api_version: apiVersion(),
        };
        this.jsPsych.pluginAPI.setTimeout(() => {
          mission.destroy();
          this.jsPsych.finishTrial(data);
        }, trial.end_screen_ms);
      });
      mission.start();
    };
    run().catch((e) => {
      console.error('usar-mission:', e);
      this.jsPsych.finishTrial({ error: String(e?.message ?? e), api_version: apiVersion() });
    });
  }
}

export default UsarMissionPlugin;
