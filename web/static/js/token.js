// The API token (CENAV_API_TOKEN of the server): a small field in the top bar, kept in this
// browser's localStorage and sent by api.js as `Authorization: Bearer <token>` on every
// request. A 401 from any request opens the field with a hint, so a stack started with a
// token never leaves the user with a bare "401".

import { h, showBanner } from "./dom.js";

export const TOKEN_KEY = "cenav-token";

/** The stored token, or "" when none. */
export function storedToken() {
  return localStorage.getItem(TOKEN_KEY) || "";
}

/** Store `token` (or forget it when empty). */
export function setToken(token) {
  if (token) localStorage.setItem(TOKEN_KEY, token);
  else localStorage.removeItem(TOKEN_KEY);
}

/**
 * Put the token control into `bar` (the top bar): a button that shows whether a token is
 * set and opens a form to enter, replace or forget it.
 */
export function mountTokenControl(bar) {
  const status = h("button", { type: "button", id: "token-toggle", class: "token-toggle",
                              "aria-expanded": "false", "aria-controls": "token-form" });
  const input = h("input", { type: "password", id: "api-token", autocomplete: "off",
                             placeholder: "CENAV_API_TOKEN", "aria-label": "API token", size: "24" });
  const hint = h("span", { id: "token-hint", role: "status" });
  const form = h("form", { id: "token-form", class: "token-form", hidden: true },
    hint, h("label", { for: "api-token" }, "API token "), input,
    h("button", { type: "submit", id: "token-save" }, "Save"),
    h("button", { type: "button", id: "token-clear", class: "secondary",
                  onclick: () => { setToken(""); input.value = ""; refresh(); close(); } }, "Forget"));
  const refresh = () => {
    const set = Boolean(storedToken());
    status.textContent = set ? "token set" : "no token";
    status.title = set ? "requests carry your API token" : "enter the API token of this server";
    status.classList.toggle("on", set);
  };
  const open = () => { form.hidden = false; status.setAttribute("aria-expanded", "true"); input.focus(); };
  const close = () => { form.hidden = true; hint.textContent = ""; status.setAttribute("aria-expanded", "false"); };
  status.addEventListener("click", () => (form.hidden ? open() : close()));
  form.addEventListener("submit", (ev) => {
    ev.preventDefault();
    setToken(input.value.trim());
    input.value = "";
    refresh();
    close();
    showBanner("token saved: repeat the action", "info");
  });
  window.addEventListener("cenav-unauthorized", () => {
    hint.textContent = storedToken()
      ? "The server refused this token: enter the right one, then repeat the action."
      : "This server needs an API token: enter it, then repeat the action.";
    open();
  });
  refresh();
  bar.append(status, form);
}
