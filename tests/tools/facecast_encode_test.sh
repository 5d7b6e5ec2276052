#!/usr/bin/env bash
# facecast-encode as a user runs it.
set -u
ENC="$1"; CONFORM="$2"; FBA="$3"
fail=0
t=$(mktemp -d); trap 'rm -rf "$t"' EXIT
ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; fail=1; }
one_line_error() {  # command... : exits 1 with exactly one line on stderr
  "$@" 2> "$t/err" > /dev/null; local rc=$?
  [ $rc -eq 1 ] && [ "$(wc -l < "$t/err")" -eq 1 ] && grep -q "^facecast-encode: error: " "$t/err"
}
WAV=/usr/share/pocketsphinx/test/data/librivox/sense_and_sensibility_01_austen_64kb-0870.wav

"$ENC" --say "Good morning, how are you today?" --lang en -o "$t/en.ogg" --fap "$t/en.fap" --fba "$t/en.fba" \
  --visemes "$t/en.tsv" --plot "$t/en.png" 2> "$t/log" && ok "--say en" || { bad "--say en"; cat "$t/log"; }
for f in en.ogg en.fap en.fba en.tsv en.png; do [ -s "$t/$f" ] || bad "missing $f"; done
"$CONFORM" check "$t/en.ogg" > /dev/null && ok "the Ogg output conforms" || bad "en.ogg does not conform"
"$CONFORM" check "$t/en.fba" > /dev/null && ok "the .fba output conforms" || bad "en.fba does not conform"
"$FBA" decode "$t/en.ogg" "$t/dec.fap" && ok "facecast-fba decodes the Ogg face stream" || bad "decode en.ogg"
[ "$(grep -c . "$t/log")" -eq 1 ] && ok "quiet when not a terminal: one summary line" || bad "stderr: $(cat "$t/log")"
awk -F'\t' '$3 < 0 || $3 > 14 || $2 < $1 { exit 1 }' "$t/en.tsv" && ok "MPEG-4 viseme rows" || bad "viseme rows"

"$ENC" --say "ni3 hao3, wo3 shi4 facecast" --lang zh -o "$t/zh.ogg" --visemes "$t/zh.tsv" 2>/dev/null && ok "--say zh" || bad "--say zh"
awk -F'\t' '$3 > 14 { found = 1 } $3 < 0 || $3 > 19 { exit 1 } END { exit !found }' "$t/zh.tsv" \
  && ok "Table 1 visemes for zh" || bad "zh viseme rows"

# Mandarin text: aligned to the pinyin syllables' own pronunciations, Table 1 visemes of them.
espeak-ng -v cmn-latn-pinyin -w "$t/zh.wav" "ma1 ma5 mai3 yu2" 2>/dev/null
"$ENC" "$t/zh.wav" --lang zh --text "ma1 ma5 mai3 yu2" -o "$t/zhtext.ogg" --visemes "$t/zhtext.tsv" --quiet \
  && ok "--lang zh --text PINYIN" || bad "--lang zh --text"
awk -F'\t' '$3 == 1 { m = 1 } $3 == 17 { v = 1 } END { exit !(m && v) }' "$t/zhtext.tsv" \
  && ok "pinyin-aligned visemes: m and yu" || bad "pinyin-aligned visemes: $(cat "$t/zhtext.tsv")"
"$ENC" "$WAV" -o "$t/rec.ogg" --fap "$t/rec.fap" --quiet && ok "a WAV recording" || bad "WAV"
"$CONFORM" check "$t/rec.ogg" > /dev/null && ok "the recording's Ogg conforms" || bad "rec.ogg"
# English without a transcript: word recognition by default, phonetic decoding when asked.
"$ENC" "$WAV" -o "$t/words.ogg" --visemes "$t/words.tsv" --quiet && ok "a WAV recording, word recognition" || bad "WAV, words"
"$ENC" "$WAV" -o "$t/phones.ogg" --visemes "$t/phones.tsv" --recognizer phones --quiet && ok "--recognizer phones" || bad "--recognizer phones"
cmp -s "$t/words.tsv" "$t/phones.tsv" && bad "--recognizer phones gave the visemes of word recognition"
# Mandarin without text: syllable recognition by default (Table 1 visemes of pinyin), phonetic
# decoding when asked; another model needs its own --word-lm for words. A human voice (gcin-voice:
# ma3 ba4 yu2), speaking from its first sample on.
G=/usr/share/gcin-voice/ogg
ffmpeg -v error -y -i "$G/ㄇㄚ3/3.ogg" -i "$G/ㄅㄚ4/3.ogg" -i "$G/ㄩ2/3.ogg" \
  -filter_complex "[0:a][1:a][2:a]concat=n=3:v=0:a=1" -ar 16000 -ac 1 "$t/mabayu.wav" || bad "ffmpeg"
"$ENC" "$t/mabayu.wav" --lang zh -o "$t/zhsyl.ogg" --visemes "$t/zhsyl.tsv" --quiet \
  && ok "--lang zh: syllable recognition" || bad "--lang zh"
awk -F'\t' 'NR == 1 && $3 != 1 { exit 1 } $3 > 14 { t = 1 } END { exit !t }' "$t/zhsyl.tsv" \
  && ok "syllable visemes: m from the first frame, Table 1 rows" || bad "syllable visemes: $(cat "$t/zhsyl.tsv")"
"$ENC" "$t/mabayu.wav" --lang zh --recognizer phones -o "$t/zhph.ogg" --visemes "$t/zhph.tsv" --quiet \
  && ok "--lang zh --recognizer phones" || bad "--lang zh --recognizer phones"
cmp -s "$t/zhsyl.tsv" "$t/zhph.tsv" && bad "--recognizer phones gave the visemes of syllable recognition"
# --lang auto (the default): a recording's language from its first seconds, said on stderr, then
# the same path as the language named; text goes by its script.
"$ENC" "$t/mabayu.wav" -o "$t/auto.ogg" --visemes "$t/auto.tsv" 2> "$t/autolog" \
  && grep -q "language: zh (identified" "$t/autolog" && cmp -s "$t/auto.tsv" "$t/zhsyl.tsv" \
  && ok "--lang auto: gcin-voice's Mandarin takes the --lang zh path" || bad "--lang auto, Mandarin: $(cat "$t/autolog")"
"$ENC" "$WAV" -o "$t/autoen.ogg" --visemes "$t/autoen.tsv" --lang auto 2> "$t/autolog" \
  && grep -q "language: en (identified" "$t/autolog" && cmp -s "$t/autoen.tsv" "$t/words.tsv" \
  && ok "--lang auto: the librivox reader takes the --lang en path" || bad "--lang auto, English: $(cat "$t/autolog")"
"$ENC" "$WAV" -o "$t/x.ogg" --quiet 2> "$t/autolog" && [ ! -s "$t/autolog" ] \
  && ok "--lang auto --quiet says nothing" || bad "--quiet: $(cat "$t/autolog")"
# --threads 2 (the default) runs Opus and the pitch beside the recognizer and loads the English
# recognizer while --lang auto listens (a Mandarin file drops it): the same bytes as one thread.
"$ENC" "$WAV" -o "$t/x1.ogg" --quiet --threads 1 && cmp -s "$t/x1.ogg" "$t/x.ogg" \
  && ok "--threads 1 and 2: the same English file" || bad "--threads 1 changed the English .ogg"
"$ENC" "$t/mabayu.wav" -o "$t/auto1.ogg" --quiet --threads 1 && cmp -s "$t/auto1.ogg" "$t/auto.ogg" \
  && ok "--threads 1 and 2: the same Mandarin file" || bad "--threads 1 changed the Mandarin .ogg"
"$ENC" --say "ni3 hao3, wo3 shi4 facecast" -o "$t/sayauto.ogg" --visemes "$t/sayauto.tsv" 2> "$t/autolog" \
  && grep -q "language: zh" "$t/autolog" && awk -F'\t' '$3 > 14 { f = 1 } END { exit !f }' "$t/sayauto.tsv" \
  && ok "--say with toned pinyin is Mandarin" || bad "--say auto zh: $(cat "$t/autolog")"
"$ENC" --say "你好" -o "$t/sayhan.ogg" 2> "$t/autolog" && grep -q "language: zh" "$t/autolog" \
  && ok "--say with Chinese characters is Mandarin" || bad "--say auto characters: $(cat "$t/autolog")"
# A silent lead-in is read past (10 s at a time) to the speech; no speech at all is said to be so.
ffmpeg -v error -y -f lavfi -i anullsrc=r=16000:cl=mono -t 12 "$t/silence.wav" || bad "ffmpeg silence"
ffmpeg -v error -y -i "$t/silence.wav" -i "$t/mabayu.wav" -filter_complex "[0:a][1:a]concat=n=2:v=0:a=1" \
  -ar 16000 -ac 1 "$t/lead.wav" || bad "ffmpeg lead-in"
"$ENC" "$t/lead.wav" -o "$t/lead.ogg" 2> "$t/autolog" && grep -q "language: zh (identified from the first 13" "$t/autolog" \
  && ok "--lang auto reads past a silent lead-in" || bad "lead-in: $(cat "$t/autolog")"
"$ENC" "$t/silence.wav" -o "$t/silence.ogg" 2> "$t/autolog" && grep -q "language: en (no speech heard" "$t/autolog" \
  && ok "--lang auto on silence says it heard no speech" || bad "silence: $(cat "$t/autolog")"
"$ENC" --say "an old man" -o "$t/sayen.ogg" 2> "$t/autolog" && grep -q "language: en" "$t/autolog" \
  && ok "--say without Chinese characters or toned pinyin is English" || bad "--say auto en: $(cat "$t/autolog")"
"$ENC" "$WAV" -o "$t/x.ogg" --recognizer words --model /usr/share/pocketsphinx/model/en-us/en-us 2> /dev/null; [ $? -eq 2 ] \
  && ok "--recognizer words for another model without --word-lm: usage" || bad "words for --model"
"$ENC" "$WAV" -o "$t/x.ogg" --recognizer words --lang zh --dict /usr/share/pocketsphinx/model/en-us/cmudict-en-us.dict 2> /dev/null; [ $? -eq 2 ] \
  && ok "--recognizer words for zh with another dictionary: usage" || bad "words for zh --dict"
one_line_error "$ENC" "$WAV" -o "$t/x.ogg" --word-lm /no/such.lm.bin && ok "a missing --word-lm: one line, exit 1" || bad "missing --word-lm: $(cat "$t/err")"
TEXT=$(grep -i "0870" /usr/share/pocketsphinx/test/data/librivox/transcription | sed 's/ *(.*//')
"$ENC" "$WAV" --text "$TEXT" -o "$t/aligned.ogg" --quiet && ok "aligned to its transcript" || bad "--text"

one_line_error "$ENC" /no/such.wav -o "$t/x.ogg" && ok "missing WAV: one line, exit 1" || bad "missing WAV: $(cat "$t/err")"
echo "not audio" > "$t/text.wav"
one_line_error "$ENC" "$t/text.wav" -o "$t/x.ogg" && ok "a text file: one line" || bad "text file: $(cat "$t/err")"
: > "$t/empty.wav"
one_line_error "$ENC" "$t/empty.wav" -o "$t/x.ogg" && ok "an empty file: one line" || bad "empty file: $(cat "$t/err")"
"$ENC" "$WAV" -o "$t/fused.ogg" --mouth-estimator on --quiet && [ -s "$t/fused.ogg" ] \
  && ok "--mouth-estimator on" || bad "--mouth-estimator on"
"$ENC" "$WAV" -o "$t/x.ogg" --mouth-estimator maybe 2> /dev/null; [ $? -eq 2 ] && ok "bad --mouth-estimator: usage" || bad "bad --mouth-estimator"
# The face besides the mouth: on by default (lids, eyes, brows, head), --still leaves it out,
# --expression adds FAP 2, and the same input gives the same file.
used() { "$FBA" info "$1" | sed -n 's/^FAPs used *//p' | cut -d' ' -f1-; }
"$ENC" --say "Good morning. How are you today?" --lang en -o "$t/live1.ogg" --quiet
"$ENC" --say "Good morning. How are you today?" --lang en -o "$t/live2.ogg" --quiet
cmp -s "$t/live1.ogg" "$t/live2.ogg" && ok "the same input, the same stream" || bad "two runs differ"
"$ENC" --say "Good morning. How are you today?" --lang en -o "$t/still.ogg" --still --quiet
case " $(used "$t/live1.ogg") " in *" 48-5"*) ok "head, lids and brows by default: $(used "$t/live1.ogg")" ;;
  *) bad "default FAPs: $(used "$t/live1.ogg")" ;; esac
case " $(used "$t/still.ogg") " in *" 48"*|*" 19"*|*" 31"*) bad "--still: $(used "$t/still.ogg")" ;;
  *) ok "--still: the mouth alone ($(used "$t/still.ogg"))" ;; esac
"$ENC" --say "Good morning." --lang en -o "$t/joy.ogg" --expression joy:0.6 --quiet \
  && case " $(used "$t/joy.ogg") " in *" 2-"*|*" 2 "*) ok "--expression joy:0.6: FAP 2" ;;
       *) bad "--expression: $(used "$t/joy.ogg")" ;; esac || bad "--expression joy:0.6"
"$ENC" --say hi -o "$t/x.ogg" --expression happy 2> "$t/err"; [ $? -eq 2 ] && grep -q "joy sadness" "$t/err" \
  && ok "bad --expression: usage naming the expressions" || bad "bad --expression: $(cat "$t/err")"
"$ENC" --say hi --lang fr -o "$t/x.ogg" 2> /dev/null; [ $? -eq 2 ] && ok "bad --lang: usage" || bad "bad --lang"
"$ENC" --say hi 2> /dev/null; [ $? -eq 2 ] && ok "no -o: usage" || bad "no -o"
# The bitrate (issue 16): planned by default, the derived FAPs left to the header's table;
# --unplanned codes every frame; --kbps N picks Opus's bitrate so that the file comes near N.
rate() { "$FBA" info "$1" | sed -n 's/^bitrate *\([0-9.]*\) kbit.s (whole file), \([0-9.]*\) kbit.*/\1 \2/p'; }
planes() { "$FBA" info "$1" | sed -n 's/^planes *\([0-9]*\) .*/\1/p'; }
frames() { "$FBA" info "$1" | sed -n 's/^frames *\([0-9]*\) .*/\1/p'; }
"$ENC" "$WAV" -o "$t/planned.ogg" --quiet && "$ENC" "$WAV" -o "$t/each.ogg" --unplanned --quiet \
  || bad "encode planned/unplanned"
[ "$(planes "$t/planned.ogg")" -lt "$(frames "$t/planned.ogg")" ] && [ "$(planes "$t/each.ogg")" -eq "$(frames "$t/each.ogg")" ] \
  && ok "planned by default ($(planes "$t/planned.ogg") planes for $(frames "$t/planned.ogg") frames), --unplanned codes every frame" \
  || bad "planes: planned $(planes "$t/planned.ogg"), unplanned $(planes "$t/each.ogg") of $(frames "$t/each.ogg")"
"$FBA" info "$t/planned.ogg" | grep -q "^derived .*51<-4" && ok "the outer lips derived by the header's table" \
  || bad "no interpolation table: $("$FBA" info "$t/planned.ogg" | grep derived)"
"$ENC" "$WAV" -o "$t/fba.ogg" --fba "$t/fba.fba" --quiet && ! "$FBA" info "$t/fba.ogg" | grep -q "^derived" \
  && ok "--fba: every FAP sent (a raw stream has no header for the table)" || bad "--fba still derives FAPs"
for k in 8 18; do
  "$ENC" "$WAV" -o "$t/k$k.ogg" --kbps $k --quiet || bad "--kbps $k"
  set -- $(rate "$t/k$k.ogg")
  awk -v r="$1" -v k=$k 'BEGIN { exit !(r > k * 0.85 && r < k * 1.05) }' \
    && ok "--kbps $k: $1 kbit/s in all, face $2" || bad "--kbps $k: $1 kbit/s"
done
"$ENC" "$WAV" -o "$t/x.ogg" --kbps 4 2> /dev/null; [ $? -eq 2 ] && ok "--kbps 4: usage (8 at least)" || bad "--kbps 4"
exit $fail
