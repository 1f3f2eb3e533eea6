// Tokenizes RPL files with the extension's TextMate grammar, as VS Code
// does (vscode-textmate on oniguruma), and prints every token as JSON:
// {"file": [[line, start, end, [scopes…]], …], …}. tests/highlight.rs
// compares it with the rpl lexer's tokens.
import fs from "node:fs";
import path from "node:path";
import { createRequire } from "node:module";
import { fileURLToPath } from "node:url";

const require = createRequire(import.meta.url);
const vsctm = require("vscode-textmate");
const oniguruma = require("vscode-oniguruma");

const here = path.dirname(fileURLToPath(import.meta.url));
const wasm = fs.readFileSync(require.resolve("vscode-oniguruma/release/onig.wasm")).buffer;
await oniguruma.loadWASM(wasm);
const registry = new vsctm.Registry({
  onigLib: Promise.resolve({
    createOnigScanner: (p) => new oniguruma.OnigScanner(p),
    createOnigString: (s) => new oniguruma.OnigString(s),
  }),
  loadGrammar: async (scope) => {
    if (scope !== "source.rpl") return null;
    const file = path.join(here, "..", "syntaxes", "rpl.tmLanguage.json");
    return vsctm.parseRawGrammar(fs.readFileSync(file, "utf8"), file);
  },
});
const grammar = await registry.loadGrammar("source.rpl");
const out = {};
for (const file of process.argv.slice(2)) {
  const lines = fs.readFileSync(file, "utf8").split("\n");
  let state = vsctm.INITIAL;
  const toks = [];
  lines.forEach((text, i) => {
    const r = grammar.tokenizeLine(text, state);
    for (const t of r.tokens) toks.push([i, t.startIndex, t.endIndex, t.scopes]);
    state = r.ruleStack;
  });
  out[file] = toks;
}
process.stdout.write(JSON.stringify(out));
