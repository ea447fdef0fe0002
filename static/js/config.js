// Controller configuration editor: GET /config, edit numbers and switches, PUT with the version
// (optimistic concurrency: a 409 means somebody else saved first; reload and edit again).

import { api } from "./api.js";

const $ = (id) => document.getElementById(id);

export class ConfigEditor {
  constructor(say) {
    this.say = say; // (text, ok)
    this.version = null;
    this.config = null;
    $("config-load").onclick = () => this.load();
    $("config-save").onclick = () => this.save();
  }

  async load() {
    try {
      const got = await api("GET", "/config");
      this.version = got.version;
      this.config = got.config;
      this.render();
      $("config-version").textContent = `version ${got.version}`;
    } catch (err) { this.say(`config: ${err.message}`, false); }
  }

  render() {
    const root = $("config-form");
    root.innerHTML = "";
    for (const [section, value] of Object.entries(this.config)) {
      const fs = document.createElement("fieldset");
      const lg = document.createElement("legend");
      lg.textContent = section;
      fs.appendChild(lg);
      const fields = value !== null && typeof value === "object" ? Object.entries(value) : [[null, value]];
      for (const [name, v] of fields) {
        const path = name === null ? [section] : [section, name];
        const label = document.createElement("label");
        label.className = "cfg";
        const input = document.createElement("input");
        input.dataset.path = JSON.stringify(path);
        if (typeof v === "boolean") { input.type = "checkbox"; input.checked = v; }
        else if (typeof v === "number") { input.type = "number"; input.step = "any"; input.value = String(v); input.dataset.int = Number.isInteger(v) ? "1" : ""; }
        else { input.type = "text"; input.value = v === null ? "" : String(v); input.disabled = true; }
        label.append(`${name ?? section} `, input);
        fs.appendChild(label);
      }
      root.appendChild(fs);
    }
  }

  async save() {
    if (!this.config) { await this.load(); return; }
    const edited = JSON.parse(JSON.stringify(this.config));
    for (const input of document.querySelectorAll("#config-form input")) {
      if (input.disabled) continue;
      const path = JSON.parse(input.dataset.path);
      let v = input.type === "checkbox" ? input.checked : Number(input.value);
      if (input.type === "number" && input.dataset.int && Number.isInteger(v)) v = Math.trunc(v);
      if (path.length === 1) edited[path[0]] = v; else edited[path[0]][path[1]] = v;
    }
    try {
      const saved = await api("PUT", "/config", { version: this.version, config: edited });
      this.version = saved.version;
      this.config = saved.config;
      $("config-version").textContent = `version ${saved.version}`;
      this.say(`config saved (version ${saved.version}), applied between two ticks`);
    } catch (err) {
      this.say(`config refused — ${err.message}${err.status === 409 ? " (reload and edit again)" : ""}`, false);
    }
  }
}
