// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco 3 job type: Hair Preview regression renders, sharded over the farm.
//
// Install: copy this file into the `scripts/` folder next to the flamenco-manager
// executable and restart the Manager (the job type is named after the file:
// "hair-regress"). Every Worker needs Blender with the Hair Preview extension
// installed and enabled, reachable through the Manager's `{blender}` variable.
//
// One "blender" task per shard runs
//   {blender} -b SCENE.blend -c hair_preview regress SCENE.blend --baseline DIR --frames A..B
//       [--camera NAME ...] --lod L --threshold F --pixel-threshold P
//       --shard I/N --result RESULTS_DIR/shard-I-of-N.json --out RESULTS_DIR/pictures --keep-going
// (the scene named again after the verb: the command opens it whether or not Blender
// loaded the file given before -c; the pictures in one folder for the merged page)
// and one "misc" task, after all of them, runs
//   {blender} -b -c hair_preview regress-merge RESULTS_DIR/shard-1-of-N.json ...
//       --junit RESULTS_DIR/results.xml --html RESULTS_DIR/report.html
// Both use the "exec" command: no shell, so every file is listed explicitly.

const JOB_TYPE = {
    label: "Hair Preview Regression",
    description: "Render the Hair Preview regression shots in shards on the farm, compare them " +
        "with the baselines and merge the verdicts into one JUnit file and HTML report",
    settings: [
        // Filled in by Flamenco's Blender add-on (the path of the submitted, packed file).
        { key: "blendfile", type: "string", subtype: "file_path", required: true,
          eval: "bpy.data.filepath", visible: "web",
          description: "Blend file whose hair is rendered" },

        // Settings for the artist or pipeline to determine:
        { key: "baseline_dir", type: "string", subtype: "dir_path", required: true, visible: "visible",
          description: "Folder with the baseline EXRs and baseline.json (regress --baseline), on storage the Workers can read" },
        { key: "frames", type: "string", required: true, visible: "visible",
          eval: "f\"{C.scene.frame_start}..{C.scene.frame_end}\"",
          evalInfo: { showLinkButton: true, description: "Scene frame range" },
          description: "Frames to render, as A..B (like 1..24)" },
        { key: "cameras", type: "string", default: "", visible: "visible",
          description: "Camera objects, comma separated (like 'Front, Side'); empty: the scene camera" },
        { key: "lod", type: "string", choices: ["raster", "thinned", "volume", "auto"], default: "auto", visible: "visible",
          description: "Level of detail: every strand (raster), a widened share of them (thinned), the volume, or picked per object by screen size (auto)" },
        { key: "meshes", type: "bool", default: true, visible: "visible",
          description: "Draw the scene's meshes with the hair (they hide it, shadow it and take its shadow); off: the hair alone (regress --no-meshes)" },
        { key: "threshold", type: "float", default: 0.05, propargs: { min: 0 }, visible: "visible",
          description: "The largest mean FLIP error a shot may have and pass" },
        { key: "pixel_threshold", type: "float", default: 0.01, propargs: { min: 0 }, visible: "visible",
          description: "The largest share of a shot's pixels above the per-pixel FLIP level that passes" },
        { key: "shards", type: "int32", default: 4, propargs: { min: 1 }, visible: "visible",
          description: "Number of render tasks the shots are split into (at most frames x cameras)" },
        { key: "results_dir", type: "string", subtype: "dir_path", required: true, visible: "visible",
          description: "Folder the Workers write the shard results, results.xml (JUnit) and report.html into" },
    ],
};

// The regress verb refuses more frames than this in one run.
const MAX_FRAMES = 100001;

function compileJob(job) {
    const s = readSettings(job.settings || {});
    print("hair-regress:", s.shots, "shots in", s.shards, "shards, results in", s.resultsDir);

    const resultFiles = [];
    const shardTasks = [];
    for (let i = 1; i <= s.shards; i++) {
        const resultFile = path.join(s.resultsDir, `shard-${i}-of-${s.shards}.json`);
        resultFiles.push(resultFile);

        const args = ["-b", s.blendfile, "-c", "hair_preview", "regress", s.blendfile,
                      "--baseline", s.baselineDir,
                      "--frames", s.frames];
        for (const camera of s.cameras) {
            args.push("--camera", camera);
        }
        args.push("--lod", s.lod,
                  "--threshold", s.threshold,
                  "--pixel-threshold", s.pixelThreshold,
                  "--shard", `${i}/${s.shards}`,
                  "--result", resultFile,
                  "--out", path.join(s.resultsDir, "pictures"),
                  "--keep-going");
        if (!s.meshes) {
            args.push("--no-meshes");
        }

        const task = author.Task(`hair-regress-shard-${i}-of-${s.shards}`, "blender");
        task.addCommand(author.Command("exec", { exe: "{blender}", args: args }));
        shardTasks.push(task);
    }

    const mergeArgs = ["-b", "-c", "hair_preview", "regress-merge"].concat(resultFiles,
        ["--junit", path.join(s.resultsDir, "results.xml"),
         "--html", path.join(s.resultsDir, "report.html")]);
    const mergeTask = author.Task("hair-regress-merge", "misc");
    mergeTask.addCommand(author.Command("exec", { exe: "{blender}", args: mergeArgs }));
    for (const task of shardTasks) {
        mergeTask.addDependency(task);
    }

    // Flamenco copies a task when it is added: add each one complete.
    for (const task of shardTasks) {
        job.addTask(task);
    }
    job.addTask(mergeTask);
}

// -- settings ------------------------------------------------------------------------------

function fail(key, message) {
    throw `hair-regress: setting "${key}": ${message}`;
}

// The submitted value, or the job type's default where the submission left it out
// (the Blender add-on sends every setting; the web API need not).
function settingValue(settings, key) {
    const value = settings[key];
    if (value !== undefined && value !== null) {
        return value;
    }
    for (const setting of JOB_TYPE.settings) {
        if (setting.key === key && setting.default !== undefined) {
            return setting.default;
        }
    }
    return undefined;
}

function readSettings(settings) {
    const s = {
        blendfile: pathSetting(settings, "blendfile", "save the blend file and submit it from Blender"),
        baselineDir: pathSetting(settings, "baseline_dir", "give the folder of the baseline EXRs"),
        resultsDir: pathSetting(settings, "results_dir", "give a folder the Workers can write"),
        lod: lodSetting(settings),
        meshes: boolSetting(settings, "meshes"),
        threshold: thresholdSetting(settings, "threshold"),
        pixelThreshold: thresholdSetting(settings, "pixel_threshold"),
        cameras: cameraSetting(settings),
    };
    const range = frameSetting(settings);
    s.frames = `${range[0]}..${range[1]}`;
    const frameCount = range[1] - range[0] + 1;
    const cameraCount = Math.max(s.cameras.length, 1);
    s.shots = frameCount * cameraCount;
    s.shards = shardSetting(settings, frameCount, cameraCount);
    return s;
}

function pathSetting(settings, key, hint) {
    const value = settingValue(settings, key);
    if (typeof value !== "string") {
        fail(key, `expected a path, got ${JSON.stringify(value)}`);
    }
    if (value.trim() === "") {
        fail(key, `is empty: ${hint}`);
    }
    if (value.startsWith("//")) {
        fail(key, `"${value}" is relative to the blend file, which the Workers open from elsewhere: ` +
             "use an absolute path (untick Relative Path in the file browser)");
    }
    return value;
}

function frameSetting(settings) {
    const value = settingValue(settings, "frames");
    const text = typeof value === "string" ? value : "";
    const match = /^\s*(\d+)\s*\.\.\s*(\d+)\s*$/.exec(text);
    if (!match) {
        fail("frames", `expected a frame range A..B of whole frames >= 0 (like 1..24), got ${JSON.stringify(value)}`);
    }
    const first = parseInt(match[1], 10);
    const last = parseInt(match[2], 10);
    if (first > last) {
        fail("frames", `expected A..B with A <= B, got "${text.trim()}" (${first} is after ${last})`);
    }
    if (last - first + 1 > MAX_FRAMES) {
        fail("frames", `${last - first + 1} frames is more than a run's ${MAX_FRAMES}`);
    }
    return [first, last];
}

// The regress verb names a shot's files after its camera with everything but
// [A-Za-z0-9_.-] replaced by "_"; two cameras that give one name are refused there.
function cameraFileName(camera) {
    return camera.replace(/[^A-Za-z0-9_.-]/g, "_") || "_";
}

function cameraSetting(settings) {
    const value = settingValue(settings, "cameras");
    if (typeof value !== "string") {
        fail("cameras", `expected camera names separated by commas, got ${JSON.stringify(value)}`);
    }
    const cameras = [];
    const byFileName = {};
    for (const part of value.split(",")) {
        const camera = part.trim();
        if (camera === "" || cameras.indexOf(camera) >= 0) {
            continue;
        }
        if (camera.startsWith("-")) {
            fail("cameras", `camera "${camera}" starts with "-", which the command line takes for an option`);
        }
        const fileName = cameraFileName(camera);
        if (Object.prototype.hasOwnProperty.call(byFileName, fileName)) {
            fail("cameras", `cameras "${byFileName[fileName]}" and "${camera}" give the same file name "${fileName}"`);
        }
        byFileName[fileName] = camera;
        cameras.push(camera);
    }
    return cameras;
}

function boolSetting(settings, key) {
    const value = settingValue(settings, key);
    if (typeof value !== "boolean") {
        fail(key, `expected true or false, got ${JSON.stringify(value)}`);
    }
    return value;
}

function lodSetting(settings) {
    const value = settingValue(settings, "lod");
    const choices = ["raster", "thinned", "volume", "auto"];
    if (choices.indexOf(value) < 0) {
        fail("lod", `expected one of ${choices.join(", ")}, got ${JSON.stringify(value)}`);
    }
    return value;
}

function toNumber(value) {
    if (typeof value === "number") {
        return value;
    }
    if (typeof value === "string" && value.trim() !== "") {
        return Number(value);
    }
    return NaN;
}

// Blender's float properties are 32-bit: 0.05 arrives as 0.05000000074505806. Seven
// significant digits give back the value that was typed, for a clean command line.
function formatFloat(value) {
    return String(Number(value.toPrecision(7)));
}

function thresholdSetting(settings, key) {
    const value = settingValue(settings, key);
    const number = toNumber(value);
    if (!Number.isFinite(number) || number < 0) {
        fail(key, `must be a finite number >= 0, got ${JSON.stringify(value)}`);
    }
    return formatFloat(number);
}

function shardSetting(settings, frameCount, cameraCount) {
    const value = settingValue(settings, "shards");
    const shards = toNumber(value);
    if (!Number.isInteger(shards) || shards < 1) {
        fail("shards", `must be a whole number >= 1, got ${JSON.stringify(value)}`);
    }
    const shots = frameCount * cameraCount;
    if (shards > shots) {
        const cameraText = cameraCount === 1 ? "1 camera" : `${cameraCount} cameras`;
        fail("shards", `${shards} shards is more than the ${shots} shots to render ` +
             `(${frameCount} frames x ${cameraText}): use at most ${shots}`);
    }
    return shards;
}
