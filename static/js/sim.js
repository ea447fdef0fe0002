// Simulation driving: keyboard and gamepad (browser Gamepad API) set-points, trajectories,
// current, "reset simulation". Its answers go to the sim panel's own message line.

const $ = (id) => document.getElementById(id);
const AREA = "sim-message";

/** "linear 12.3 / 70 s", or "linear done (70 s)" past its end; "" without a trajectory. */
export function trajectoryText(sim) {
  if (!sim || !sim.trajectory) return "";
  const t = sim.trajectory_t_s, dur = sim.trajectory_duration_s;
  if (dur !== null && dur !== undefined && t !== null && t !== undefined && t >= dur) return `${sim.trajectory} done (${dur.toFixed(0)} s)`;
  const tt = t === null || t === undefined ? "—" : t.toFixed(1);
  return `${sim.trajectory} ${tt} / ${dur === null || dur === undefined ? "—" : dur.toFixed(0)} s`;
}
const MAX_SPEED = 0.6; // m/s, the paper's trajectories stay below 0.35 m/s
const SEND_PERIOD_MS = 200;

export class SimDriver {
  constructor(command, getUi) {
    this.command = command;
    this.getUi = getUi;
    this.surge = 0;
    this.yawDeg = 0;
    this.depth = 1.5;
    this.dirty = false;
    this.lastSent = 0;
    this.gamepadIndex = null;
    $("drive-go").onclick = () => {
      this.surge = Number($("surge-input").value);
      this.depth = Number($("depth-input").value);
      this.yawDeg = Number($("yaw-input").value);
      this.send(true);
    };
    $("trajectory-go").onclick = () => {
      const name = $("trajectory-select").value;
      if (name) this.command(`trajectory ${name}`, "PUT", "/sim/rov", { kind: "trajectory", name }, AREA);
    };
    $("current-go").onclick = () => {
      const x = Number($("current-x").value), y = Number($("current-y").value);
      this.command("current", "PUT", "/sim/current", { current_m_s: [x, y, 0] }, AREA);
    };
    $("sim-reset").onclick = async () => {
      const r = await this.command("reset simulation", "POST", "/sim/reset", undefined, AREA);
      if (r) { this.surge = 0; this.yawDeg = 0; $("surge-input").value = "0"; $("yaw-input").value = "0"; }
    };
    window.addEventListener("keydown", (e) => this.onKey(e));
    window.addEventListener("gamepadconnected", (e) => { this.gamepadIndex = e.gamepad.index; $("gamepad-status").textContent = `gamepad: ${e.gamepad.id.slice(0, 24)}`; });
    window.addEventListener("gamepaddisconnected", () => { this.gamepadIndex = null; $("gamepad-status").textContent = "no gamepad"; });
    setInterval(() => this.poll(), 50);
  }

  simActive() { const ui = this.getUi(); return ui.info && ui.info.plant_kind === "sim" && ui.role === "operator" && !ui.replay; }

  onKey(e) {
    if (!this.simActive()) return;
    const tag = (e.target && e.target.tagName) || "";
    if (tag === "INPUT" || tag === "SELECT" || tag === "TEXTAREA") return;
    const k = e.key.toLowerCase();
    const before = [this.surge, this.yawDeg, this.depth].join();
    if (k === "w" || k === "arrowup") this.surge = Math.min(MAX_SPEED, this.surge + 0.05);
    else if (k === "s" || k === "arrowdown") this.surge = Math.max(-MAX_SPEED, this.surge - 0.05);
    else if (k === "a" || k === "arrowleft") this.yawDeg -= 15;
    else if (k === "d" || k === "arrowright") this.yawDeg += 15;
    else if (k === "r") this.depth = Math.max(0, this.depth - 0.1);
    else if (k === "f") this.depth = Math.min(50, this.depth + 0.1);
    else if (k === "x") this.surge = 0;
    else return;
    e.preventDefault();
    this.yawDeg = ((this.yawDeg + 540) % 360) - 180;
    this.surge = Math.round(this.surge * 100) / 100;
    this.depth = Math.round(this.depth * 10) / 10;
    if ([this.surge, this.yawDeg, this.depth].join() !== before) this.dirty = true;
  }

  poll() {
    if (this.gamepadIndex !== null && navigator.getGamepads && this.simActive()) {
      const gp = navigator.getGamepads()[this.gamepadIndex];
      if (gp) {
        const dead = (v) => (Math.abs(v) < 0.12 ? 0 : v);
        const surge = Math.round(-dead(gp.axes[1] || 0) * MAX_SPEED * 100) / 100;
        const turn = dead(gp.axes[0] || 0) * 6; // deg per poll
        const dz = dead(gp.axes[3] || 0) * 0.02;
        if (surge !== this.surge || turn || dz) {
          this.surge = surge;
          this.yawDeg = ((this.yawDeg + turn + 540) % 360) - 180;
          this.depth = Math.min(50, Math.max(0, this.depth + dz));
          this.dirty = true;
        }
      }
    }
    this.send(false);
  }

  send(force) {
    $("drive-value").textContent = `${this.surge.toFixed(2)} m/s · ${this.yawDeg.toFixed(0)}° · ${this.depth.toFixed(1)} m`;
    const now = performance.now();
    if (!force && (!this.dirty || now - this.lastSent < SEND_PERIOD_MS)) return;
    this.dirty = false;
    this.lastSent = now;
    this.command("drive", "PUT", "/sim/rov", {
      kind: "setpoint",
      surge_speed_m_s: this.surge,
      depth_m: this.depth,
      yaw_rad: (this.yawDeg * Math.PI) / 180,
      sway_speed_m_s: 0,
    }, AREA);
  }
}
