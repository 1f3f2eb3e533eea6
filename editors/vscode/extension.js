// The VS Code extension: RPL's grammar (package.json contributes it),
// `rpl lsp` as the language server and `rpl debug` as the debug adapter,
// both started over stdio.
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
  // The debugger: `rpl debug` speaks the Debug Adapter Protocol on stdio.
  const rpl = () => vscode.workspace.getConfiguration("rpl").get("debug.path", "rpl");
  context.subscriptions.push(
    vscode.debug.registerDebugAdapterDescriptorFactory("rpl", {
      createDebugAdapterDescriptor: () => new vscode.DebugAdapterExecutable(rpl(), ["debug"]),
    }),
    // A tick forwards or back: `rplStepTick`, a request of rpl's own.
    vscode.commands.registerCommand("rpl.stepTick", () => stepTick(false)),
    vscode.commands.registerCommand("rpl.stepTickBack", () => stepTick(true))
  );
  return client.start();
}

function stepTick(reverse) {
  const s = vscode.debug.activeDebugSession;
  return s && s.type === "rpl" ? s.customRequest("rplStepTick", { reverse }) : undefined;
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
