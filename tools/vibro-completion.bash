# bash completion for vibro (installed as share/bash-completion/completions/vibro).
# Everything is asked of the vibro being completed, so it matches that build: subcommands from
# `vibro --help`, options from `vibro CMD --help`, scene keys from `vibro help keys` (the scene
# key table that `vibro help scene` prints).
_vibro() {
  local cur prev cmd vibro=${COMP_WORDS[0]}
  cur=${COMP_WORDS[COMP_CWORD]}
  prev=${COMP_WORDS[COMP_CWORD-1]}
  if [ "$COMP_CWORD" -eq 1 ]; then
    local cmds
    cmds=$("$vibro" --help 2>/dev/null | sed -n 's/^  \([a-z][a-z]*\) .*/\1/p')
    COMPREPLY=($(compgen -W "$cmds --help --version" -- "$cur"))
    return
  fi
  cmd=${COMP_WORDS[1]}
  if [ "$cmd" = help ]; then
    local topics
    topics=$("$vibro" help 2>/dev/null | sed -n 's/^help topics: //p' | tr -d ',')
    COMPREPLY=($(compgen -W "$topics" -- "$cur"))
    return
  fi
  case "$prev" in
    -s|--set|--vary)
      local keys
      keys=$("$vibro" help keys 2>/dev/null)
      compopt -o nospace 2>/dev/null
      COMPREPLY=($(compgen -W "$keys" -S = -- "$cur"))
      return ;;
    -o|--out)
      COMPREPLY=($(compgen -d -- "$cur"))
      return ;;
  esac
  if [[ "$cur" == -* ]]; then
    local opts
    opts=$("$vibro" "$cmd" --help 2>/dev/null | grep -o -- '--[a-z][a-z-]*' | sort -u)
    COMPREPLY=($(compgen -W "$opts" -- "$cur"))
    return
  fi
  COMPREPLY=($(compgen -f -- "$cur"))
}
complete -F _vibro vibro
