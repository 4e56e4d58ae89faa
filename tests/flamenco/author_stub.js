// A stand-in for Flamenco 3's job-compiler API, to compile a job type without a Manager.
//
//   node author_stub.js JOB_TYPE.js [SETTINGS.json | -]
//
// Loads the job-type file into a fresh `vm` context in strict mode (the Manager's Goja
// compiles scripts strict) with the globals the Manager gives a script -- `author`
// (Task, Command), `path` (join, dirname, basename, stem: Flamenco's forward-slash
// crosspath), `print` -- and nothing else: no `process`, `require` or `frameChunker`.
// With SETTINGS (a JSON file, or `-` for stdin) it calls compileJob({settings, ...}) and
// prints one JSON object on stdout:
//   {"job_type": JOB_TYPE,
//    "tasks": [{"name", "type", "commands": [{"name", "parameters", "total_step_count"}],
//               "dependencies": [task names]}, ...]}
// Without SETTINGS it prints {"job_type": JOB_TYPE, "tasks": null}.
// A thrown error goes to stderr as one line, with exit status 1; bad usage is status 2.
// The script's print() output goes to stderr, so stdout stays JSON.
//
// Like the Manager, job.addTask() keeps the task as it is at that moment (Go copies the
// struct), author.Command() copies its parameters, and a dependency must be a task of
// this job.
"use strict";

const fs = require("fs");
const nodePath = require("path");
const vm = require("vm");

class CompileError extends Error {}

function usage(message) {
    process.stderr.write(`author_stub: ${message}\nusage: node author_stub.js JOB_TYPE.js [SETTINGS.json | -]\n`);
    process.exit(2);
}

function plain(value) {
    // Parameters cross into Go as plain data; JSON keeps only that.
    return value === undefined ? undefined : JSON.parse(JSON.stringify(value));
}

function makeAuthor() {
    let nextId = 1;
    const tasks = new Set();

    function Task(name, type) {
        name = String(name === undefined ? "" : name).trim();
        type = String(type === undefined ? "" : type).trim();
        if (name === "") {
            throw new CompileError("author.Task(name, type): name is required");
        }
        if (type === "") {
            throw new CompileError("author.Task(name, type): type is required");
        }
        const task = {
            _id: nextId++,
            name: name,
            type: type,
            commands: [],
            dependencies: [],
            addCommand(command) {
                if (!command || command._kind !== "command") {
                    throw new CompileError(`task ${name}: addCommand() takes an author.Command()`);
                }
                task.commands.push(command);
            },
            addDependency(other) {
                if (!tasks.has(other)) {
                    throw new CompileError(`task ${name}: addDependency() takes an author.Task()`);
                }
                task.dependencies.push(other);
            },
        };
        tasks.add(task);
        return task;
    }

    function Command(name, parameters, totalStepCount) {
        if (typeof name !== "string" || name === "") {
            throw new CompileError("author.Command(name, parameters): name is required");
        }
        return {
            _kind: "command",
            name: name,
            parameters: plain(parameters || {}),
            total_step_count: totalStepCount || 0,
        };
    }

    return { author: { Task: Task, Command: Command }, tasks: tasks };
}

// Flamenco's path module wraps pkg/crosspath: Go's path functions, forward slashes out.
function toSlash(p) {
    return String(p).split("\\").join("/");
}

const flamencoPath = {
    join(...elements) {
        const kept = elements.map(String).filter((e) => e !== "");
        return kept.length ? toSlash(nodePath.posix.join(...kept)) : "";
    },
    dirname(p) {
        p = toSlash(p);
        if (p === "") {
            return ".";
        }
        const cut = p.lastIndexOf("/");
        if (cut < 0) {
            return ".";
        }
        return cut === 0 ? "/" : p.slice(0, cut);
    },
    basename(p) {
        return nodePath.posix.basename(toSlash(p)) || (toSlash(p).startsWith("/") ? "/" : ".");
    },
    stem(p) {
        const base = flamencoPath.basename(p);
        const ext = nodePath.posix.extname(base);
        return base.slice(0, base.length - ext.length);
    },
};

function messageOf(error) {
    // Errors made inside the context are another realm's Error: no instanceof.
    if (error !== null && typeof error === "object" && typeof error.message === "string") {
        return error.message;
    }
    return String(error);
}

function main(argv) {
    if (argv.length < 1 || argv.length > 2) {
        usage("expected a job-type file and optionally a settings file");
    }
    const scriptPath = argv[0];
    let source;
    try {
        source = fs.readFileSync(scriptPath, "utf8");
    } catch (error) {
        usage(`cannot read ${scriptPath}: ${error.message}`);
    }
    let settings = null;
    if (argv.length === 2) {
        try {
            const text = argv[1] === "-" ? fs.readFileSync(0, "utf8") : fs.readFileSync(argv[1], "utf8");
            settings = JSON.parse(text);
        } catch (error) {
            usage(`cannot read settings ${argv[1]}: ${error.message}`);
        }
        if (settings === null || typeof settings !== "object" || Array.isArray(settings)) {
            usage("settings must be a JSON object");
        }
    }

    const { author, tasks } = makeAuthor();
    const printed = [];
    const context = vm.createContext({
        author: author,
        path: flamencoPath,
        print: (...parts) => {
            const line = parts.map((p) => (typeof p === "string" ? p : JSON.stringify(p))).join(" ");
            printed.push(line);
            process.stderr.write(line + "\n");
        },
    });

    // Same line numbers as the file: the directive goes on its first line.
    vm.runInContext('"use strict"; ' + source, context, { filename: scriptPath, timeout: 5000 });
    const jobType = vm.runInContext("typeof JOB_TYPE === 'undefined' ? undefined : JOB_TYPE", context);
    const compileJob = vm.runInContext("typeof compileJob === 'function' ? compileJob : undefined", context);
    if (jobType === undefined) {
        throw new CompileError(`${scriptPath} does not define a JOB_TYPE object`);
    }
    if (compileJob === undefined) {
        throw new CompileError(`${scriptPath} does not define a compileJob(job) function`);
    }
    if (settings === null) {
        return { job_type: plain(jobType), tasks: null };
    }

    const added = [];
    const job = {
        name: "stub job",
        created: new Date(0),
        priority: 50,
        settings: settings,
        metadata: {},
        addTask(task) {
            if (!tasks.has(task)) {
                throw new CompileError("job.addTask() takes an author.Task()");
            }
            // A snapshot, as the Manager keeps a copy of the task as it is now.
            added.push({ task: task, commands: task.commands.slice(), dependencies: task.dependencies.slice() });
        },
    };
    context.__stubJob = job;
    vm.runInContext("compileJob(__stubJob)", context, { timeout: 5000 });
    delete context.__stubJob;

    const addedTasks = new Set(added.map((a) => a.task));
    return {
        job_type: plain(jobType),
        tasks: added.map((a) => ({
            name: a.task.name,
            type: a.task.type,
            commands: a.commands.map((c) => ({
                name: c.name, parameters: c.parameters, total_step_count: c.total_step_count,
            })),
            dependencies: a.dependencies.map((d) => {
                if (!addedTasks.has(d)) {
                    throw new CompileError(`task ${a.task.name} depends on ${d.name}, which is not in the job`);
                }
                return d.name;
            }),
        })),
    };
}

let output;
try {
    output = main(process.argv.slice(2));
} catch (error) {
    process.stderr.write(messageOf(error).split("\n")[0] + "\n");
    process.exit(1);
}
process.stdout.write(JSON.stringify(output, null, 1) + "\n");
