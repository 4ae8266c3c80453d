// The REST API (docs/api.md) as the page calls it: JSON in and out, the bearer token for
// mutating calls asked once and kept in sessionStorage (this tab only, gone when it
// closes), and every refusal shown as the API words it.

const TOKEN_KEY = "regait.api_token";

export class ApiRefusal extends Error {
  constructor(status, code, message) {
    super(message);
    this.status = status;
    this.code = code;
  }
}

// A message at the page's corner: refusals in red, confirmations in green.
export function notify(text, ok = false) {
  const box = document.getElementById("notices");
  const item = document.createElement("div");
  item.className = ok ? "notice ok" : "notice";
  item.textContent = text;
  item.setAttribute("role", ok ? "status" : "alert");
  box.append(item);
  setTimeout(() => item.remove(), ok ? 4000 : 12000);
  while (box.children.length > 5) box.firstChild.remove();
}

function askToken() {
  const dialog = document.getElementById("token-dialog");
  const input = document.getElementById("token-input");
  input.value = "";
  return new Promise((resolve) => {
    dialog.addEventListener("close", () => {
      const token = dialog.returnValue === "ok" ? input.value.trim() : "";
      resolve(token);
    }, { once: true });
    dialog.showModal();
    input.focus();
  });
}

export function forgetToken() {
  sessionStorage.removeItem(TOKEN_KEY);
}

// GET (no body) or a mutating call (`method`, `body` as JSON). Resolves with the parsed
// answer; rejects with ApiRefusal (status, code, the API's message), already shown.
export async function api(path, { method = "GET", body } = {}) {
  const mutating = method !== "GET";
  for (let attempt = 0; attempt < 2; ++attempt) {
    const headers = {};
    if (mutating) {
      let token = sessionStorage.getItem(TOKEN_KEY);
      if (!token) {
        token = await askToken();
        if (!token) {
          const refusal = new ApiRefusal(0, "no_token", `${method} ${path}: not sent without the API token`);
          notify(refusal.message);
          throw refusal;
        }
        sessionStorage.setItem(TOKEN_KEY, token);
      }
      headers["Authorization"] = "Bearer " + token;
    }
    if (body !== undefined) headers["Content-Type"] = "application/json";
    let response;
    try {
      response = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
    } catch (e) {
      const refusal = new ApiRefusal(0, "unreachable", `${method} ${path}: the daemon is unreachable (${e.message})`);
      if (mutating) notify(refusal.message);
      throw refusal;
    }
    let answer = null;
    try {
      answer = await response.json();
    } catch {
      answer = null;
    }
    if (response.ok) return answer;
    const code = answer && answer.error ? answer.error : "http_" + response.status;
    const message = answer && answer.message ? answer.message : response.statusText;
    if (response.status === 401 && mutating && attempt === 0) {
      // a wrong or replaced token: ask again, once
      forgetToken();
      notify(`${method} ${path}: 401 ${code}: ${message}`);
      continue;
    }
    const refusal = new ApiRefusal(response.status, code, `${method} ${path}: ${response.status} ${code}: ${message}`);
    if (mutating || response.status !== 503) notify(refusal.message);
    throw refusal;
  }
  throw new ApiRefusal(401, "unauthorized", `${method} ${path}: refused twice`);
}
