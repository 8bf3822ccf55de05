// Independent reader check: read an MCAP file with Foxglove's TypeScript libraries, the ones its
// app is built on, and print what they found as JSON. Every chunk and the data section go through
// CRC validation twice: front to back (McapStreamReader) and through the index
// (McapIndexedReader). Every message is decoded: protobuf through the file's own
// FileDescriptorSet (protobufjs, as Foxglove does), JSON through JSON.parse.
//
// usage: node check.mjs FILE.mcap
import { readFile } from "node:fs/promises";

import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { loadDecompressHandlers, protobufFromDescriptor } from "@mcap/support";
import descriptor from "protobufjs/ext/descriptor/index.js";

const file = process.argv[2];
const bytes = new Uint8Array(await readFile(file));
const decompressHandlers = await loadDecompressHandlers();

// Front to back, validating chunk CRCs and the data section CRC.
const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
stream.append(bytes);
const schemas = new Map();
const channels = new Map();
const streamCounts = {};
let footer = false;
for (let record; (record = stream.nextRecord()) !== undefined; ) {
  if (record.type === "Schema") schemas.set(record.id, record);
  if (record.type === "Channel") channels.set(record.id, record);
  if (record.type === "Message") {
    const topic = channels.get(record.channelId).topic;
    streamCounts[topic] = (streamCounts[topic] ?? 0) + 1;
  }
  if (record.type === "Footer") footer = true;
}
if (!stream.done()) throw new Error("stream reader did not reach the end of the file");

// Through the summary and index, validating each chunk's CRC.
const readable = {
  size: async () => BigInt(bytes.length),
  read: async (offset, size) => bytes.subarray(Number(offset), Number(offset + size)),
};
const indexed = await McapIndexedReader.Initialize({ readable, decompressHandlers });
const indexedCounts = {};
const decoders = new Map();
const samples = {};
let decoded = 0;
let lastTime = -1n;
let ordered = true;
for await (const message of indexed.readMessages({ validateCrcs: true })) {
  const channel = indexed.channelsById.get(message.channelId);
  const schema = indexed.schemasById.get(channel.schemaId);
  indexedCounts[channel.topic] = (indexedCounts[channel.topic] ?? 0) + 1;
  if (message.logTime < lastTime) ordered = false;
  lastTime = message.logTime;
  let decode = decoders.get(channel.id);
  if (decode === undefined) {
    if (channel.messageEncoding === "protobuf") {
      const set = descriptor.FileDescriptorSet.decode(schema.data);
      const type = protobufFromDescriptor(set).lookupType(schema.name);
      decode = (data) => type.toObject(type.decode(data), { longs: String });
    } else if (channel.messageEncoding === "json") {
      const text = new TextDecoder();
      decode = (data) => JSON.parse(text.decode(data));
    } else {
      throw new Error(`unexpected message encoding ${channel.messageEncoding}`);
    }
    decoders.set(channel.id, decode);
  }
  const value = decode(message.data);
  decoded += 1;
  if (!(channel.topic in samples)) {
    samples[channel.topic] = summarise(schema.name, value);
  }
}

function summarise(schemaName, value) {
  if (schemaName === "foxglove.CompressedImage") {
    return { format: value.format, bytes: value.data.length, frame_id: value.frame_id };
  }
  if (schemaName === "foxglove.ImageAnnotations") {
    return { points: value.points?.length ?? 0, texts: value.texts?.length ?? 0 };
  }
  if (schemaName === "foxglove.LocationFix") {
    return { latitude: value.latitude, longitude: value.longitude };
  }
  if (schemaName === "foxglove.SceneUpdate") {
    return { entities: (value.entities ?? []).map((e) => e.id) };
  }
  return { keys: Object.keys(value).sort() };
}

const metadata = {};
for await (const record of indexed.readMetadata()) {
  metadata[record.name] = Object.fromEntries(record.metadata);
}

console.log(
  JSON.stringify({
    footer,
    profile: indexed.header.profile,
    library: indexed.header.library,
    schemas: [...indexed.schemasById.values()].map((s) => [s.name, s.encoding]),
    stream: streamCounts,
    indexed: indexedCounts,
    decoded,
    ordered,
    samples,
    metadata,
  }),
);
