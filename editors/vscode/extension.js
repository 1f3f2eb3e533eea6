// The VS Code extension: RPL's grammar (package.json contributes it) and
// `rpl lsp` as the language server, started over stdio.
const vscode = require("vscode");
const { LanguageClient } = require("vscode-languageclient/node");

let client;

function activate(context) {
  const command = vscode.workspace.getConfiguration("rpl").get("server.path", "rpl");
  const server = { command, args: ["lsp"] };
  client = new LanguageClient(
    "rpl",
    "RPL language server",
    { run: server, debug: server },
    { documentSelector: [{ scheme: "file", language: "rpl" }] }
  );
  context.subscriptions.push({ dispose: () => client && client.stop() });
  return client.start();
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
