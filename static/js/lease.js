// The control lease box: who holds it (the server shows the holder's session as a tag only),
// take / request / take over / release.

import { api } from "./api.js";
import { $, ui } from "./store.js";

export function showLease(lease) {
  if (!lease) return;
  if (ui.lease && ui.lease.holder_tag !== lease.holder_tag) ui.lastHolderTag = ui.lease.holder_tag;
  ui.lease = lease;
  const held = lease.holder_tag !== null && lease.holder_tag !== undefined;
  const mine = held && lease.holder_tag === ui.sessionTag;
  let text = held ? `lease: ${mine ? "you" : lease.holder_name}` : "lease: free";
  if (lease.requested_by) text += ` · requested by ${lease.requested_by}`;
  $("lease-status").textContent = text;
  $("lease-status").title = text;
  const op = ui.role === "operator";
  $("lease-take").hidden = !op || held;
  $("lease-request").hidden = !op || !held || mine;
  $("lease-force").hidden = !op || !held || mine;
  $("lease-release").hidden = !op || !mine;
  // a viewer sees the take button disabled, with the reason (never a refusal after a click)
  if (!op) { $("lease-take").hidden = false; $("lease-take").disabled = true; $("lease-take").title = "viewer: read only"; }
}

export async function refreshLease() {
  try { showLease(await api("GET", "/lease")); } catch (_) { /* shown by the link state */ }
}

export function wireLease(command) {
  $("lease-take").onclick = async () => showLease(await command("take control", "POST", "/lease", { force: false }));
  $("lease-force").onclick = async () => showLease(await command("take over", "POST", "/lease", { force: true }));
  $("lease-request").onclick = async () => showLease(await command("request control", "POST", "/lease/request"));
  $("lease-release").onclick = async () => showLease(await command("release control", "DELETE", "/lease"));
}
